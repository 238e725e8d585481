//! PG-SLAM: photo-realistic, geometry-aware RGB-D SLAM of dynamic scenes with Gaussian
//! splatting — the thin facade that wires the crates into one [`Pipeline`].
//!
//! # Concepts
//! Per frame (the paper's algorithm, stages not built yet marked):
//! ```text
//! frame ─▶ track (stage 1, eq. 13) ─▶ [segment foreground] ─▶ map background (§V-A) ─▶ [map foreground] ─▶ keyframe
//! ```
//! Built: static background tracking, local-map mapping, alignment of neighbouring local
//! maps and loop closure. Foreground (humans, items), stage-2 tracking and the optical-flow
//! constraint come with their issues.

mod backend;
pub mod config;
pub mod demo;
mod pipeline;

pub use backend::Backend;
pub use config::{PipelineConfig, Resolution};
pub use pipeline::{FrameReport, Pipeline, StageTimes};
