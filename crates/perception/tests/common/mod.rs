//! What the integration tests share: synthetic sequences with exact ground truth.

use std::path::PathBuf;

use datasets::{OpenOptions, Sequence};
use synthetic::{ScenePreset, SynthConfig, write_sequence};

/// A `frames`-long `preset` sequence of `width`×`height` written to a temporary folder named
/// after `name`, and opened.
pub fn synthetic(
    preset: ScenePreset,
    frames: usize,
    (width, height): (u32, u32),
    name: &str,
) -> (PathBuf, Sequence) {
    let dir = std::env::temp_dir().join(format!("perception-{name}-{}", std::process::id()));
    let cfg = SynthConfig {
        preset,
        frames,
        width,
        height,
        ..SynthConfig::default()
    };
    write_sequence(&cfg, &dir, &mut |_| {}).expect("synthetic sequence written");
    let seq = Sequence::open(&dir, &OpenOptions::default()).expect("synthetic sequence opens");
    (dir, seq)
}
