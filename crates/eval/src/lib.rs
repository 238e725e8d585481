//! Evaluation for pgslam: trajectories, timestamp association, alignment and ATE statistics
//! equal to `evo` and TUM's `evaluate_ate.py`.
//!
//! # Concepts
//! - **Trajectory**: timestamped poses (`world_from_camera`), read and written in TUM format.
//! - **Association**: pairing of reference and estimate timestamps ([`Association`]).
//! - **Alignment**: the SE(3)/Sim(3) transform that best maps the estimate onto the reference
//!   (Umeyama), applied before the errors are measured.
//! - **ATE**: statistics of the translation errors of the aligned pairs ([`ate`]); the same
//!   function scores human root trajectories (e.g. against NeuMan's `humans.txt`).
//! - **RPE**: statistics of relative-motion errors over pose pairs Δ apart ([`rpe`]).
//!
//! ```text
//! reference.txt ─┐
//!                ├─ associate ─ umeyama ─ per-pair ‖ref − (sR·est + t)‖ ─ ErrorStats
//! estimate.txt ──┘
//! ```
//!
//! [`datasets`] streams frames of TUM, Bonn, NeuMan and TUM-layout folders.

mod align;
mod associate;
mod ate;
pub mod datasets;
mod error;
mod rpe;
pub mod synthetic;
mod trajectory;

pub use align::{Alignment, Similarity, umeyama};
pub use associate::{Association, associate};
pub use ate::{Ate, AteOptions, ErrorStats, ate};
pub use error::{Error, Result};
pub use rpe::{Delta, RpeComponent, RpeOptions, rpe};
pub use trajectory::Trajectory;
