//! The `pgslam` binary: `pgslam run [SEQ_DIR] --out DIR [--config F] [--max-frames N]
//! [--stride K] [--resolution full|half] [--backend cpu|wgpu]`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use eval::datasets::{OpenOptions, Sequence};
use eval::{Alignment, Association, AteOptions, Trajectory, ate};
use pgslam::{Backend, Pipeline, PipelineConfig, Resolution, demo::Demo};
use splat_core::{Camera, Frame, RenderOptions, render};

#[derive(Parser)]
#[command(
    name = "pgslam",
    version,
    about = "PG-SLAM: RGB-D Gaussian-splatting SLAM"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run SLAM on a sequence (TUM, Bonn, NeuMan or a TUM-layout folder with camera.toml);
    /// without SEQ_DIR, on the built-in demo scene.
    Run(RunArgs),
}

#[derive(Args)]
struct RunArgs {
    /// Sequence folder; omit for the built-in demo.
    seq_dir: Option<PathBuf>,
    /// Output folder for trajectory.txt, map.ply, summary.json and config.toml.
    #[arg(long, default_value = "out/run")]
    out: PathBuf,
    /// TOML file overriding the default configuration.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Process at most this many frames (after --stride).
    #[arg(long)]
    max_frames: Option<usize>,
    /// Use every K-th frame.
    #[arg(long, default_value_t = 1)]
    stride: usize,
    /// Processing resolution (overrides the config file).
    #[arg(long, value_enum)]
    resolution: Option<Resolution>,
    /// Rendering backend (overrides the config file): the CPU rasterizer or the wgpu kernels.
    #[arg(long, value_enum)]
    backend: Option<Backend>,
}

/// Frames from a dataset or the demo, with the ground truth if any.
enum Source {
    Dataset(Box<Sequence>),
    Demo(Box<Demo>),
}

impl Source {
    fn len(&self) -> usize {
        match self {
            Source::Dataset(s) => s.len(),
            Source::Demo(d) => d.len(),
        }
    }

    fn frame(&self, i: usize) -> anyhow::Result<Frame> {
        Ok(match self {
            Source::Dataset(s) => s.frame(i)?,
            Source::Demo(d) => d.frame(i)?,
        })
    }

    fn groundtruth(&self) -> Option<&Trajectory> {
        match self {
            Source::Dataset(s) => s.groundtruth.as_ref(),
            Source::Demo(d) => Some(&d.groundtruth),
        }
    }

    fn name(&self) -> String {
        match self {
            Source::Dataset(s) => s.name.clone(),
            Source::Demo(_) => "built-in demo room".into(),
        }
    }
}

fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Mean PSNR (dB) of the background map rendered at every keyframe against its image.
fn keyframe_psnr(p: &Pipeline) -> anyhow::Result<Option<f64>> {
    let map = p.background();
    let mut psnrs = Vec::new();
    for m in p.local_maps() {
        for kf in &m.keyframes {
            let out = render(
                &map,
                &Camera::from_world_pose(kf.frame.intrinsics, kf.pose),
                &RenderOptions::default(),
            )?;
            let n = out.color.as_slice().len() * 3;
            let mse: f64 = out
                .color
                .as_slice()
                .iter()
                .zip(kf.frame.rgb.as_slice())
                .flat_map(|(a, b)| {
                    (0..3).map(move |c| f64::from(a[c].clamp(0.0, 1.0) - b[c]).powi(2))
                })
                .sum::<f64>()
                / n as f64;
            psnrs.push(-10.0 * mse.max(1e-12).log10());
        }
    }
    Ok((!psnrs.is_empty()).then(|| psnrs.iter().sum::<f64>() / psnrs.len() as f64))
}

fn run(a: &RunArgs) -> anyhow::Result<()> {
    let mut config = match &a.config {
        Some(f) => PipelineConfig::from_toml_file(f)?,
        None => PipelineConfig::default(),
    };
    if let Some(r) = a.resolution {
        config.resolution = r;
    }
    if let Some(b) = a.backend {
        config.backend = b;
    }
    anyhow::ensure!(a.stride >= 1, "--stride must be at least 1");
    let source = match &a.seq_dir {
        Some(dir) => Source::Dataset(Box::new(
            Sequence::open(dir, &OpenOptions::default())
                .with_context(|| format!("opening {}", dir.display()))?,
        )),
        None => Source::Demo(Box::new(Demo::new(90))),
    };
    let indices: Vec<usize> = (0..source.len())
        .step_by(a.stride)
        .take(a.max_frames.unwrap_or(usize::MAX))
        .collect();
    anyhow::ensure!(!indices.is_empty(), "no frames to process");
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    std::fs::write(a.out.join("config.toml"), config.to_toml())?;

    eprintln!("pgslam: {} — {} frames", source.name(), indices.len());
    let bar = indicatif::ProgressBar::new(indices.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut pipeline = Pipeline::new(config).context("opening the rendering backend")?;
    let start = Instant::now();
    let (mut io_ms, mut failed) = (0.0, 0usize);
    for (n, &i) in indices.iter().enumerate() {
        let t = Instant::now();
        let frame = source.frame(i)?;
        io_ms += t.elapsed().as_secs_f64() * 1e3;
        let report = pipeline.process(frame)?;
        failed += usize::from(!report.tracked);
        let fps = (n + 1) as f64 / start.elapsed().as_secs_f64();
        let loss = report
            .mapping_loss
            .map_or(String::new(), |l| format!(", map loss {l:.4}"));
        bar.set_message(format!("{fps:.2} fps{loss}"));
        bar.inc(1);
    }
    bar.finish();
    let wall_s = start.elapsed().as_secs_f64();

    pipeline
        .trajectory()
        .write_tum(&a.out.join("trajectory.txt"))?;
    let map = pipeline.background();
    splat_core::ply::write_ply(
        &a.out.join("map.ply"),
        &map,
        splat_core::ply::PlyLayout::Standard,
    )?;
    let ate_cm = match source.groundtruth() {
        Some(gt) => {
            // evo_ape tum GT EST -a --t_max_diff 0.02
            let opts = AteOptions {
                alignment: Alignment::Se3,
                association: Association::Nearest,
                max_difference_s: 0.02,
                offset_s: 0.0,
            };
            Some(ate(gt, pipeline.trajectory(), &opts)?.stats)
        }
        None => None,
    };
    let psnr = keyframe_psnr(&pipeline)?;
    let frames = indices.len();
    let summary = serde_json::json!({
        "sequence": source.name(),
        "backend": pipeline.backend_name(),
        "frames": frames,
        "tracking_failures": failed,
        "wall_s": wall_s,
        "fps": frames as f64 / wall_s,
        "stage_ms": {
            "io": io_ms,
            "tracking": pipeline.times.tracking_ms,
            "mapping": pipeline.times.mapping_ms,
        },
        "peak_rss_mib": peak_rss_mib(),
        "gaussians": map.len(),
        "local_maps": pipeline.local_maps().count(),
        "loops_closed": pipeline.loops().iter().map(|l| serde_json::json!({"reference": l.reference, "newest": l.reference + l.corrections.len(), "overlap": l.overlap, "fit": l.fit, "correction_m": l.measured.translation.length(), "correction_deg": l.measured.angle_rad().to_degrees()})).collect::<Vec<_>>(),
        "keyframes": pipeline.local_maps().map(|m| m.keyframes.len()).sum::<usize>(),
        "keyframe_psnr_db": psnr,
        "ate": ate_cm.map(|s| serde_json::json!({"pairs": s.pairs, "rmse_m": s.rmse, "mean_m": s.mean, "std_m": s.std, "max_m": s.max})),
    });
    std::fs::write(
        a.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    print_summary(&a.out, &summary);
    Ok(())
}

fn print_summary(out: &Path, s: &serde_json::Value) {
    println!(
        "frames {}  fps {:.2}  Gaussians {}  local maps {}",
        s["frames"],
        s["fps"].as_f64().unwrap_or(0.0),
        s["gaussians"],
        s["local_maps"]
    );
    if let Some(rmse) = s["ate"]["rmse_m"].as_f64() {
        println!(
            "ATE RMSE {:.2} cm over {} pairs",
            100.0 * rmse,
            s["ate"]["pairs"]
        );
    }
    if let Some(p) = s["keyframe_psnr_db"].as_f64() {
        println!("keyframe PSNR {p:.2} dB");
    }
    println!("results in {}", out.display());
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Run(a) => run(&a),
    }
}
