//! PG-SLAM: photo-realistic, geometry-aware RGB-D SLAM of dynamic scenes with Gaussian
//! splatting — the thin facade that wires the crates into one [`Pipeline`] and one [`run`]
//! loop. The `pgslam` binary is the `pgslam-cli` crate.
//!
//! # Concepts
//! Per frame (the paper's algorithm, stages not built yet in brackets):
//! ```text
//! frame ─▶ predict ─▶ stage 1 (eq. 13) ─▶ [masks, foreground maps, stage 2, flow] ─▶ background mapping (§V) ─▶ record
//! ```
//! Built: static background tracking, local-map mapping, alignment of neighbouring local
//! maps and loop closure (`mapping_bg::BackgroundMap`). Foreground (humans, items), stage-2
//! tracking and the optical-flow constraint come with their issues.
//!
//! ```no_run
//! use pgslam::{Pipeline, PipelineConfig, RunOptions};
//! # fn f() -> Result<(), Box<dyn std::error::Error>> {
//! let seq = datasets::Sequence::open("fr1_rpy".as_ref(), &Default::default())?;
//! let run = pgslam::run(Pipeline::new(PipelineConfig::default())?, &seq, &RunOptions::default(), &mut |_| std::ops::ControlFlow::Continue(()))?;
//! println!("ATE {:?}", run.summary.ate.map(|a| a.rmse_m));
//! # Ok(()) }
//! ```

mod backend;
mod checkpoint;
mod config;
mod config_check;
mod error;
mod masks_out;
mod mcap_log;
mod output;
mod pipeline;
mod plots;
mod png;
mod precomputed_flow;
mod recovery;
mod run;
mod saved_run;

pub use backend::Backend;
pub use config::{FlowConfig, ItemsConfig, PerceptionConfig, PipelineConfig, Resolution};
pub use error::{Error, Result};
pub use mcap_log::McapLog;
pub use output::{outputs, prepare_out_dir, write_config, write_results};
pub use pipeline::{FrameReport, KeyframePsnr, Pipeline, SeenPerson, StageTimes, StageTwoReport};
pub use png::write_rgb_png;
pub use precomputed_flow::PrecomputedFlow;
pub use recovery::{Blackout, RecoveryConfig};
pub use run::{
    ATE_CONVENTION, AteSummary, BadFramePolicy, BlackoutFrame, FrameOutcome, FrameProgress,
    LoopSummary, Run, RunOptions, RunStatus, RunSummary, SkippedFrame, StageMs, StageTwoSummary,
    run,
};
pub use saved_run::{KeyframeQuality, SavedRun, median_depth, orbit};
