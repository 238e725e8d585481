//! Where the networks and the runtime are found. The converted MediaPipe models are committed
//! under the workspace's `models/mediapipe/` (provenance, licence and checksums there); a
//! different folder can be named with `PGSLAM_MODELS`. ONNX Runtime is located by `ort-env`
//! (`ORT_DYLIB_PATH`, or where `cargo xtask setup` puts it).

use std::path::PathBuf;

/// Environment variable overriding the models folder.
pub const MODELS_ENV: &str = "PGSLAM_MODELS";

/// The selfie segmentation model's file name.
pub const SELFIE_SEGMENTATION: &str = "selfie_segmentation.onnx";
/// The BlazePose (full) landmark model's file name.
pub const POSE_LANDMARK: &str = "pose_landmark_full.onnx";

/// The folder holding the MediaPipe models: `$PGSLAM_MODELS`, else the workspace's
/// `models/mediapipe` (known at build time).
pub fn models_dir() -> PathBuf {
    std::env::var_os(MODELS_ENV).map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/mediapipe"
            ))
        },
        PathBuf::from,
    )
}
