//! What moves in a frame, for PG-SLAM's foreground mapping (§IV): person instances with body
//! landmarks, rigid items from motion, or masks computed offline — with stable ids over time.
//!
//! # Sources of instances
//! - [`PersonDetector`]: a person detector first ([`MultiPose`], MoveNet MultiPose: up to six
//!   people with boxes and keypoints), then each person's mask inside its box from depth
//!   components and selfie segmentation ([`box_mask`]), and BlazePose landmarks on the box
//!   ([`landmarks`]: 2D landmarks, visibility, 3D world landmarks in metres, the root position
//!   of the paper's real-scale rule). The networks are Apache-2.0 models converted to ONNX
//!   (`models/human-models/`, `models/mediapipe/`, reproducibly by their `convert.py`), run by
//!   ONNX Runtime through `ort-env`.
//! - [`motion`]: items without any network — pixels whose optical flow disagrees with the
//!   flow the camera motion induces at their depth, grouped by depth-connected components,
//!   plus items already tracked.
//! - [`PrecomputedMasks`]: instance-id PNGs and a class map from any offline segmenter.
//! - [`geometric`]: no network at all — what disagrees with the rendered static background
//!   after stage-1 tracking, grown into regions.
//!
//! [`InstanceTracker`] associates instances over time (mask IoU after carrying the previous
//! masks along the flow, then position in the world for those hidden or cut off a while) with
//! births and deaths.
//!
//! ```no_run
//! # fn f(frame: &splat_core::Frame) -> perception::Result<()> {
//! let detector = perception::PersonDetector::load_default(Default::default())?;
//! for p in detector.detect(&frame.rgb, Some((&frame.depth, &frame.intrinsics)))?.persons {
//!     println!("person of {} px, score {:.2}", p.instance.area(), p.detection.score);
//! }
//! # Ok(()) }
//! ```

mod associate;
pub mod box_mask;
pub mod centernet;
pub mod components;
mod crop;
mod error;
pub mod geometric;
mod instance;
pub mod landmarks;
mod models;
pub mod motion;
pub mod multipose;
mod network;
mod persons;
mod precomputed;
mod segment;

pub use associate::{
    InstanceTracker, InstanceTrackerConfig, Placement, Track, TrackEvents, warp_mask,
    world_position,
};
pub use box_mask::{BoxMaskConfig, box_mask};
pub use error::{Error, Result};
pub use geometric::{BackgroundView, GeometricConfig, GeometricMasks, geometric_check};
pub use instance::{BBox, Class, Instance, area, bbox, id_image, iou, union};
pub use landmarks::{BodyLandmarks, CropWindow, PoseLandmarker};
pub use models::{
    CENTERNET, MODELS_ENV, MULTIPOSE, POSE_LANDMARK, SELFIE_SEGMENTATION, models_dir,
};
pub use multipose::{MultiPose, PoseBox};
pub use persons::{Detection, Person, PersonConfig, PersonDetector, Rejection};
pub use precomputed::PrecomputedMasks;
pub use segment::PersonSegmenter;
