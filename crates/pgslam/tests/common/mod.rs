//! What the pipeline's integration tests share: synthetic sequences with exact ground truth.

use std::path::PathBuf;

use datasets::Sequence;

/// A synthetic `walking_human` sequence (seed 7) at 320×240 of `frames` frames in a temporary
/// folder named after `name`, opened.
pub fn walking_human(frames: usize, name: &str) -> (PathBuf, Sequence) {
    let name = format!("pgslam-{name}");
    synthetic::temporary_sequence(
        synthetic::ScenePreset::WalkingHuman,
        frames,
        (320, 240),
        &name,
    )
    .expect("synthetic sequence written and opened")
}
