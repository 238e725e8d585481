//! What the pipeline's integration tests share: synthetic sequences with exact ground truth.

use std::path::PathBuf;

use datasets::Sequence;

/// A synthetic `preset` sequence (seed 7) of `frames` frames at `size` in a temporary folder
/// named after `name`, opened.
pub fn synthetic_sequence(
    preset: synthetic::ScenePreset,
    frames: usize,
    size: (u32, u32),
    name: &str,
) -> (PathBuf, Sequence) {
    let name = format!("pgslam-{name}");
    synthetic::temporary_sequence(preset, frames, size, &name)
        .expect("synthetic sequence written and opened")
}

/// A synthetic `walking_human` sequence at 320×240 ([`synthetic_sequence`]).
pub fn walking_human(frames: usize, name: &str) -> (PathBuf, Sequence) {
    synthetic_sequence(
        synthetic::ScenePreset::WalkingHuman,
        frames,
        (320, 240),
        name,
    )
}
