//! `pgslam synth` (and `cargo xtask synth`): writes a synthetic dynamic RGB-D sequence with full ground truth.

use std::path::PathBuf;
use std::time::Instant;

use synthetic::{ScenePreset, SynthConfig, write_sequence};

/// Arguments of `pgslam synth`.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// static_room, moving_box, walking_human, crowd, walking_halfsphere or person_tracking.
    #[arg(long, default_value = "walking_human")]
    preset: String,
    /// Number of frames (30 Hz).
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Seed of textures, motions and sensor noise (same seed → identical files).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Image width and height.
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// See `--width`.
    #[arg(long, default_value_t = 480)]
    height: u32,
    /// Output folder (TUM layout), e.g. datasets/synthetic/walking_human.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `pgslam synth`.
pub fn run(a: &SynthArgs) -> anyhow::Result<()> {
    let preset: ScenePreset = a.preset.parse().map_err(anyhow::Error::msg)?;
    let cfg = SynthConfig {
        preset,
        frames: a.frames,
        seed: a.seed,
        width: a.width,
        height: a.height,
        ..SynthConfig::default()
    };
    let t = Instant::now();
    let bar = indicatif::ProgressBar::new(a.frames as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let s = write_sequence(&cfg, &a.out, &mut |n| bar.set_position(n as u64))?;
    bar.finish_and_clear();
    println!(
        "{} frames of {:?} (seed {}) in {:.1} s → {}; depth holes {:.1} %, flow occluded {:.1} %",
        s.frames,
        preset,
        a.seed,
        t.elapsed().as_secs_f64(),
        a.out.display(),
        100.0 * s.depth_holes,
        100.0 * s.occluded
    );
    Ok(())
}
