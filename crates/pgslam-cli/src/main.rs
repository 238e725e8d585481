//! The `pgslam` binary:
//! - `pgslam run [SEQ_DIR] --out DIR [--config F] [--max-frames N] [--stride K]
//!   [--resolution full|half] [--backend cpu|wgpu] [--on-bad-frame skip|stop] …`
//!   (`pgslam run --help` lists all); exits 130 after SIGINT/SIGTERM, with the results written
//! - `pgslam render RUN_DIR --time T --out FILE.png [--pose …] [--orbit DEG] [--keyframes]`
//! - `pgslam synth --preset P --out DIR [--frames N] [--seed S] [--width W --height H]`

mod render;
mod synth;

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use datasets::{FrameSource, OpenOptions, Ros2Options, Ros2Recording, Sequence};
use perception::PrecomputedMasks;
use pgslam::{
    Backend, BadFramePolicy, Blackout, FrameOutcome, Pipeline, PipelineConfig, Resolution, Run,
    RunOptions, RunStatus,
};
use synthetic::DemoRoom;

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
    /// Run SLAM on a sequence (TUM, Bonn, NeuMan, a TUM-layout folder with camera.toml, or a
    /// ROS 2 MCAP recording); without SEQ_DIR, on the built-in demo scene.
    Run(RunArgs),
    /// Write a synthetic dynamic RGB-D sequence with full ground truth (camera, items, humans,
    /// masks, flow).
    Synth(synth::SynthArgs),
    /// Render a finished or interrupted run from its folder (any processed time, the estimated
    /// or a given camera, a small orbit) to PNG, and its keyframes' PSNR/SSIM.
    Render(render::RenderArgs),
}

#[derive(Args)]
struct RunArgs {
    /// Sequence folder, or a ROS 2 recording (`REC.mcap`); omit for the built-in demo.
    seq_dir: Option<PathBuf>,
    /// With a ROS 2 recording: the colour topic (sensor_msgs/msg/Image or CompressedImage);
    /// default: the only image topic whose name has no "depth".
    #[arg(long)]
    rgb_topic: Option<String>,
    /// With a ROS 2 recording: the depth topic (sensor_msgs/msg/Image, 16UC1 mm or 32FC1 m);
    /// default: the only image topic whose name has "depth".
    #[arg(long)]
    depth_topic: Option<String>,
    /// Output folder for trajectory.txt, map.ply, summary.json and config.toml. A folder that
    /// holds an earlier run is refused unless --force; one with other files always.
    #[arg(long, default_value = "out/run")]
    out: PathBuf,
    /// Replace the earlier run in --out.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Continue the interrupted or failed run in --out from its checkpoint, with its own
    /// config.toml (give the same SEQ_DIR, --stride and --max-frames).
    #[arg(long, conflicts_with_all = ["config", "resolution", "backend"])]
    resume: bool,
    /// Save the whole run state to OUT/checkpoint.bin every this many keyframes and on an
    /// interrupt, for --resume (0: never).
    #[arg(long, default_value_t = 10, value_name = "KEYFRAMES")]
    checkpoint_every: usize,
    /// TOML file overriding the default configuration.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Process at most this many frames (after --stride).
    #[arg(long)]
    max_frames: Option<usize>,
    /// Use every K-th frame.
    #[arg(long, default_value_t = 1)]
    stride: usize,
    /// Processing resolution, full or half (overrides the config file).
    #[arg(long)]
    resolution: Option<Resolution>,
    /// Rendering backend, cpu or wgpu (overrides the config file).
    #[arg(long)]
    backend: Option<Backend>,
    /// Camera file (`camera.toml` format) overriding the calibration the sequence's layout
    /// implies; needed for TUM-layout folders whose name does not say freiburg1/2/3.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Offline instance masks (`<timestamp>.png` instance ids + `classes.json`): their
    /// instances are dynamic, besides what the `[perception]` sources find.
    #[arg(long)]
    masks: Option<PathBuf>,
    /// Offline forward optical flow for the rigid items (`<timestamp>.flo`, t → t+1, with
    /// optional `<timestamp>_occ.png`; the `flow/` folder of a synthetic sequence) in place
    /// of DIS. A frame without its file stops the run.
    #[arg(long)]
    flow: Option<PathBuf>,
    /// An SMPL body model (`.npz`, converted once by `models/convert_smpl_pkl.py`) for the
    /// humans (`[humans] enabled = true`) instead of the licence-free OpenBody. Give it again
    /// with --resume: a checkpoint holds no body model.
    #[arg(long, value_name = "FILE.npz")]
    body: Option<PathBuf>,
    /// Write each frame's dynamic pixels and instances into OUT/masks/ (16-bit PNG: 0 static,
    /// 1 dynamic, 2 + id per tracked instance; classes.json), the layout --masks reads.
    #[arg(long)]
    save_masks: bool,
    /// Write an MCAP log of the run (input images, dynamic masks, model view, poses, trajectory,
    /// Gaussian centres, people's skeletons) that Foxglove opens; docs/outputs.md lists the
    /// topics.
    #[arg(long, value_name = "FILE.mcap")]
    log: Option<PathBuf>,
    /// With --log: log the background map's Gaussian centres every this many frames.
    #[arg(long, default_value_t = 10, value_name = "FRAMES", value_parser = clap::value_parser!(u64).range(1..))]
    log_map_every: u64,
    /// A frame that cannot be loaded (missing or corrupt image): skip it with a warning
    /// (listed in summary.json, no pose for it) or stop the run.
    #[arg(long, default_value = "skip", value_name = "skip|stop")]
    on_bad_frame: BadFramePolicy,
}

/// Frames in the demo scene's length when no sequence is given.
const DEMO_FRAMES: usize = 90;

fn config(a: &RunArgs) -> anyhow::Result<PipelineConfig> {
    if a.resume {
        let own = a.out.join("config.toml");
        return PipelineConfig::from_toml_file(&own)
            .with_context(|| format!("--resume reads the run's configuration, {}", own.display()));
    }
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
    Ok(config)
}

/// Exit status of a run ended by SIGINT/SIGTERM (128 + SIGINT, the shell's convention).
const EXIT_INTERRUPTED: u8 = 130;

fn run(a: &RunArgs) -> anyhow::Result<ExitCode> {
    let config = config(a)?;
    let run = match &a.seq_dir {
        Some(file) if file.extension().is_some_and(|e| e == "mcap") => {
            let opts = Ros2Options {
                rgb_topic: a.rgb_topic.clone(),
                depth_topic: a.depth_topic.clone(),
                camera_file: a.camera.clone(),
                max_difference_s: None,
            };
            let rec = Ros2Recording::open(file, &opts)
                .with_context(|| format!("opening the ROS 2 recording {}", file.display()))?;
            eprintln!(
                "pgslam: colour {}, depth {}, {} frames ({} colour messages without depth)",
                rec.rgb_topic,
                rec.depth_topic,
                rec.len(),
                rec.unpaired_rgb
            );
            run_source(a, config, &rec)
        }
        Some(dir) => {
            let opts = OpenOptions {
                camera_file: a.camera.clone(),
                ..OpenOptions::default()
            };
            let seq =
                Sequence::open(dir, &opts).with_context(|| format!("opening {}", dir.display()))?;
            run_source(a, config, &seq)
        }
        None => run_source(a, config, &DemoRoom::new(DEMO_FRAMES)),
    };
    let run = run.map_err(|e| {
        if a.out.join("summary.json").is_file() {
            e.context(format!(
                "the run failed; {} holds its results up to the failure (summary.json status \"failed\"; --resume continues from its last checkpoint)",
                a.out.display()
            ))
        } else {
            e
        }
    })?;
    print_summary(a, &run);
    if run.summary.status == RunStatus::Interrupted {
        eprintln!(
            "pgslam: interrupted after {} of {} frames; the results so far are in {} (status \"interrupted\"; --resume continues)",
            run.summary.frames_done,
            run.summary.frames_total,
            a.out.display()
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

/// A flag set by SIGINT or SIGTERM; a second signal ends the process at once.
fn interrupt_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Registered first, so it sees the flag before this signal sets it.
        signal_hook::flag::register_conditional_shutdown(
            signal,
            i32::from(EXIT_INTERRUPTED),
            Arc::clone(&flag),
        )?;
        signal_hook::flag::register(signal, Arc::clone(&flag))?;
    }
    Ok(flag)
}

/// The run loop with a progress bar; SIGINT/SIGTERM end it after the current frame.
fn run_source<S: FrameSource>(
    a: &RunArgs,
    config: PipelineConfig,
    source: &S,
) -> anyhow::Result<Run> {
    let opts = RunOptions {
        stride: a.stride,
        max_frames: a.max_frames,
        save_masks: a.save_masks.then(|| a.out.join("masks")),
        results: Some(a.out.clone()),
        on_bad_frame: a.on_bad_frame,
        checkpoint_every: a.checkpoint_every,
        log: a.log.clone(),
        log_map_every: a.log_map_every as usize,
        resume: a.resume,
    };
    if !a.resume {
        pgslam::prepare_out_dir(&a.out, a.force)?;
        pgslam::write_config(&a.out, &config)?;
    }
    let mut pipeline = Pipeline::new(config).context("starting the pipeline")?;
    if let Some(file) = &a.body {
        let body = smpl::BodyModel::load_npz(file)
            .with_context(|| format!("loading the body model {}", file.display()))?;
        pipeline = pipeline.with_body_model(Arc::new(body));
    }
    if let Some(dir) = &a.masks {
        let masks = PrecomputedMasks::open(dir)
            .with_context(|| format!("opening the masks in {}", dir.display()))?;
        pipeline = pipeline.with_precomputed_masks(masks);
    }
    if let Some(dir) = &a.flow {
        pipeline = pipeline.with_precomputed_flow(pgslam::PrecomputedFlow::open(dir)?);
    }
    let stop = interrupt_flag()?;
    let total = (source.len().div_ceil(a.stride.max(1))).min(a.max_frames.unwrap_or(usize::MAX));
    eprintln!("pgslam: {} — {total} frames", source.name());
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let trace = std::env::var_os("PGSLAM_TRACE").is_some();
    // Above the bar on a terminal; plain lines when stderr is not one (the bar is hidden then,
    // and its own `println` with it).
    let say = |line: String| bar.suspend(|| eprintln!("{line}"));
    // The blackout under way: what is missing, and since how many frames.
    let mut blackout: Option<(Blackout, usize)> = None;
    let run = pgslam::run(pipeline, source, &opts, &mut |p| {
        match p.outcome {
            FrameOutcome::Processed(report) => {
                match (blackout, report.blackout) {
                    (Some((was, n)), now) if now != Some(was) => say(format!(
                        "frame {}: {was} over after {n} frames; tracking {}",
                        p.index,
                        if report.tracked {
                            "resumed"
                        } else {
                            "not resumed yet"
                        }
                    )),
                    _ => {}
                }
                blackout = match (blackout, report.blackout) {
                    (Some((was, n)), Some(now)) if now == was => Some((was, n + 1)),
                    (_, Some(now)) => {
                        say(format!(
                            "warning: frame {}: {now}; {}",
                            p.index,
                            match now {
                                Blackout::NoDepth => "no pose and no mapping until depth returns",
                                Blackout::NoImage => "tracked on depth alone, not mapped",
                            }
                        ));
                        Some((now, 1))
                    }
                    (_, None) => None,
                };
                let loss = report
                    .mapping_loss
                    .map_or(String::new(), |l| format!(", map loss {l:.4}"));
                bar.set_message(format!(
                    "{:.2} fps, dynamic {:.1} %{loss}",
                    p.fps,
                    100.0 * report.dynamic_fraction
                ));
                if trace {
                    say(format!(
                        "frame {}: tracked {}, dynamic {:.2} %, behind the map {:.2} %, \
                         along its edges {:.2} %",
                        p.processed,
                        report.tracked,
                        100.0 * report.dynamic_fraction,
                        100.0 * report.behind_fraction,
                        100.0 * report.edge_fraction
                    ));
                }
            }
            FrameOutcome::Skipped(s) => {
                say(format!("warning: skipped frame {}: {}", s.index, s.reason));
            }
        }
        bar.inc(1);
        if stop.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    bar.finish();
    Ok(run?)
}

fn print_summary(a: &RunArgs, run: &Run) {
    let s = &run.summary;
    println!(
        "frames {}  fps {:.2}  Gaussians {}  local maps {}",
        s.frames_done, s.fps, s.gaussians, s.local_maps
    );
    if !s.skipped_frames.is_empty() {
        println!(
            "skipped {} unreadable frames (listed in summary.json)",
            s.skipped_frames.len()
        );
    }
    if let Some(ate) = &s.ate {
        println!(
            "ATE RMSE {:.2} cm over {} pairs ({})",
            100.0 * ate.rmse_m,
            ate.pairs,
            ate.convention
        );
    }
    if let (Some(p), Some(ps)) = (s.keyframe_psnr_db, s.keyframe_psnr_static_db) {
        println!("keyframe PSNR {p:.2} dB (static pixels {ps:.2} dB)");
    }
    println!(
        "dynamic pixels {:.1} % of all; left out, not dynamic: behind the map {:.1} %, \
         along its edges {:.1} %",
        100.0 * s.dynamic_fraction,
        100.0 * s.behind_fraction,
        100.0 * s.edge_fraction
    );
    println!("results in {}:", a.out.display());
    for (path, what) in pgslam::outputs(&a.out) {
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        println!("  {name:<16} {what}");
    }
    if let Some(log) = &a.log {
        println!(
            "  {:<16} MCAP log for Foxglove (docs/outputs.md)",
            log.display()
        );
    }
}

fn main() -> anyhow::Result<ExitCode> {
    match Cli::parse().command {
        Command::Run(a) => run(&a),
        Command::Synth(a) => synth::run(&a).map(|()| ExitCode::SUCCESS),
        Command::Render(a) => render::run(&a).map(|()| ExitCode::SUCCESS),
    }
}
