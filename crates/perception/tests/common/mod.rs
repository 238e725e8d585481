//! What the integration tests share: synthetic sequences with exact ground truth.

use std::path::PathBuf;

use datasets::Sequence;
use synthetic::ScenePreset;

/// A `frames`-long `preset` sequence of `width`×`height` written to a temporary folder named
/// after `name`, and opened.
pub fn synthetic(
    preset: ScenePreset,
    frames: usize,
    size: (u32, u32),
    name: &str,
) -> (PathBuf, Sequence) {
    synthetic::temporary_sequence(preset, frames, size, &format!("perception-{name}"))
        .expect("synthetic sequence written and opened")
}
