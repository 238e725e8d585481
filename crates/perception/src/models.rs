//! Where the networks and the runtime are found. The converted models are committed under the
//! workspace's `models/` (MediaPipe's in `mediapipe/`, MoveNet and CenterNet in
//! `human-models/`; provenance, licence and checksums beside each); a different root can be
//! named with `PGSLAM_MODELS`.
//! ONNX Runtime is located by `ort-env` (`ORT_DYLIB_PATH`, or where `cargo xtask setup` puts
//! it).

use std::path::PathBuf;

/// Environment variable overriding the models root folder.
pub const MODELS_ENV: &str = "PGSLAM_MODELS";

/// The selfie segmentation model, relative to the models root.
pub const SELFIE_SEGMENTATION: &str = "mediapipe/selfie_segmentation.onnx";
/// The BlazePose (full) landmark model, relative to the models root.
pub const POSE_LANDMARK: &str = "mediapipe/pose_landmark_full.onnx";
/// The MoveNet MultiPose person detector, relative to the models root.
pub const MULTIPOSE: &str = "human-models/movenet_multipose.onnx";
/// The CenterNet COCO detector, relative to the models root.
pub const CENTERNET: &str = "human-models/centernet.onnx";

/// The models root: `$PGSLAM_MODELS`, else the workspace's `models/` (known at build time).
pub fn models_dir() -> PathBuf {
    std::env::var_os(MODELS_ENV).map_or_else(
        || PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models")),
        PathBuf::from,
    )
}
