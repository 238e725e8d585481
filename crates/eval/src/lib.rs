//! Metrics for pgslam: timestamp association, Umeyama alignment, ATE and RPE equal to `evo` and
//! TUM's `evaluate_ate.py`, and the image metrics (PSNR, SSIM, masked PSNR) of rendered views.
//!
//! # Concepts
//! - **Association**: pairing of reference and estimate timestamps ([`Association`], shared
//!   with the dataset readers, which pair colour with depth the same way).
//! - **AlignmentMode**: the SE(3)/Sim(3) transform that best maps the estimate onto the reference
//!   (Umeyama), applied before the errors are measured ([`AlignmentMode`]).
//! - **ATE**: statistics of the translation errors of the aligned pairs ([`ate`]); the same
//!   function scores human root trajectories (e.g. against NeuMan's `humans.txt`). Two named
//!   conventions: [`AteOptions::EVO`] (`evo_ape tum GT EST -a`) and [`AteOptions::TUM`]
//!   (`evaluate_ate.py`, which the dynamic-SLAM papers report).
//! - **RPE**: statistics of relative-motion errors over pose pairs Δ apart ([`rpe`]).
//! - **Item error**: a rigid item's `world_from_item` trajectory against its reference, after
//!   the camera trajectory's alignment ([`item_error`]); relative to the camera, through the
//!   reference camera ([`via_reference_camera`]), it leaves the camera's error out.
//! - **Image metrics**: [`psnr`] and [`ssim`] over all pixels or a mask.
//!
//! ```text
//! reference.txt ─┐
//!                ├─ associate ─ umeyama ─ per-pair ‖ref − (sR·est + t)‖ ─ ErrorStats
//! estimate.txt ──┘
//! ```
//!
//! Trajectories ([`Trajectory`]) are read and written by the `datasets` crate.

mod align;
mod ate;
mod error;
mod image_metrics;
mod item;
mod rpe;

pub use align::{AlignmentMode, Similarity, umeyama};
pub use ate::{Ate, AteOptions, ErrorStats, ate};
pub use datasets::{Association, Trajectory, associate};
pub use error::{Error, Result};
pub use image_metrics::{psnr, ssim};
pub use item::{ItemError, item_error, pose_alignment, via_reference_camera};
pub use rpe::{Delta, RpeComponent, RpeOptions, rpe};
