//! The one run loop: frames from any [`FrameSource`] through a [`Pipeline`], with a typed
//! [`RunSummary`]. `pgslam run` and `cargo xtask eval` (through the binary) both use it.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use datasets::FrameSource;
use eval::AteOptions;
use tracking::StageTwoOutcome;

use crate::checkpoint::Checkpoint;
use crate::masks_out::MaskWriter;
use crate::mcap_log::McapLog;
use crate::output::RunFolder;
use crate::pipeline::KeyframePsnr;
use crate::{Blackout, Error, FrameReport, Pipeline, Result, StageTwoReport};

/// Which frames of the source a run processes, and what it writes while it runs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunOptions {
    /// Use every `stride`-th frame (≥ 1).
    pub stride: usize,
    /// Process at most this many frames (after the stride).
    pub max_frames: Option<usize>,
    /// Write each frame's dynamic pixels and instances here, in the layout `--masks DIR` reads
    /// (`<timestamp>.png` 16-bit ids at the processing resolution + `classes.json`; see
    /// `masks_out`); frames for which no mask source ran get no file.
    pub save_masks: Option<PathBuf>,
    /// The run folder, written as the run goes ([`RunFolder`]): `trajectory.txt` gains a line
    /// per frame, `summary.json` says `running` from the start, and whatever ends the run —
    /// the last frame, an interrupt, an error — leaves the final files there. The caller
    /// prepares it ([`crate::prepare_out_dir`]).
    pub results: Option<PathBuf>,
    /// What to do with a frame the source cannot load.
    pub on_bad_frame: BadFramePolicy,
    /// With [`Self::results`]: save the whole run state to `checkpoint.bin` in the run folder
    /// every this many keyframes, and when the run is interrupted (0: never).
    pub checkpoint_every: usize,
    /// Write an MCAP log of the run here ([`crate::McapLog`]; a resumed run's log holds the
    /// frames of its own session).
    pub log: Option<PathBuf>,
    /// With [`Self::log`]: log the background map every this many frames (≥ 1).
    pub log_map_every: usize,
    /// Continue the run whose folder [`Self::results`] names from its checkpoint, instead of
    /// starting over. The pipeline must have the run's configuration, and the selection
    /// (stride, `max_frames`) must be the run's; on the CPU backend the trajectory then equals
    /// that of an uninterrupted run.
    pub resume: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            stride: 1,
            max_frames: None,
            save_masks: None,
            results: None,
            on_bad_frame: BadFramePolicy::Skip,
            checkpoint_every: 10,
            log: None,
            log_map_every: 10,
            resume: false,
        }
    }
}

/// What a run does with a frame its source cannot load (a truncated PNG, a missing file).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BadFramePolicy {
    /// Leave it out: no pose for its timestamp, listed in the summary's `skipped_frames`, and
    /// reported to the progress callback.
    #[default]
    Skip,
    /// End the run with [`Error::Frame`] (status `failed`).
    Stop,
}

impl std::str::FromStr for BadFramePolicy {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "skip" => Ok(Self::Skip),
            "stop" => Ok(Self::Stop),
            other => Err(format!("'{other}' is not a bad-frame policy: skip or stop")),
        }
    }
}

/// How a run stands, as `summary.json` says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Frames are still being processed (the file is rewritten after each).
    Running,
    /// Every selected frame was handled.
    Complete,
    /// The progress callback asked to stop (`pgslam run` on SIGINT/SIGTERM).
    Interrupted,
    /// An error ended the run; the summary's `error` says which.
    Failed,
}

/// A frame the run left out.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SkippedFrame {
    /// Index in the source.
    pub index: usize,
    /// Why (the load error, naming the file and its list line).
    pub reason: String,
}

/// A blacked-out frame ([`crate::RecoveryConfig`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BlackoutFrame {
    /// Index in the source.
    pub index: usize,
    /// What it lacked.
    pub kind: Blackout,
}

/// What happened to one frame of the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameOutcome<'a> {
    /// The pipeline processed it.
    Processed(FrameReport),
    /// The source could not load it and it was left out ([`BadFramePolicy::Skip`]).
    Skipped(&'a SkippedFrame),
}

/// One handled frame, as a progress callback sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameProgress<'a> {
    /// Frames handled so far (processed or skipped), this one included.
    pub processed: usize,
    /// Frames the run will handle.
    pub total: usize,
    /// Frames per second so far.
    pub fps: f64,
    /// Index of this frame in the source.
    pub index: usize,
    /// What happened to it.
    pub outcome: FrameOutcome<'a>,
}

/// The ATE convention of every summary (`pgslam run` and `cargo xtask eval` alike): TUM's
/// `evaluate_ate.py`, as the paper's tables and the dynamic-SLAM literature report it.
pub const ATE_CONVENTION: AteOptions = AteOptions::TUM;

/// ATE of the run against the source's ground truth.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AteSummary {
    /// How it was computed, in words.
    pub convention: String,
    /// Matched pose pairs.
    pub pairs: usize,
    /// RMSE, metres.
    pub rmse_m: f64,
    /// Mean, metres.
    pub mean_m: f64,
    /// Standard deviation, metres.
    pub std_m: f64,
    /// Largest error, metres.
    pub max_m: f64,
}

/// Milliseconds per stage, summed over the run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageMs {
    /// Loading frames.
    pub io: f64,
    /// Tracking.
    pub tracking: f64,
    /// Person detection (`[perception] network`).
    #[serde(default)]
    pub detection: f64,
    /// Dynamic masks other than the detector's (geometric check, precomputed).
    pub masks: f64,
    /// Background mapping.
    pub mapping: f64,
    /// Optical flow for the flow constraint (`[tracking.flow]`).
    #[serde(default)]
    pub flow: f64,
    /// Rigid items (`[items]`): their flow, motion segmentation and maps.
    #[serde(default)]
    pub items: f64,
    /// Humans (`[humans]`): body fits and the photometric updates (eq. 4, 8).
    #[serde(default)]
    pub humans: f64,
}

impl StageMs {
    /// Each stage's mean over `frames` processed frames; `None` when none was processed.
    pub fn per_frame(&self, frames: usize) -> Option<Self> {
        let n = frames as f64;
        (frames > 0).then(|| Self {
            io: self.io / n,
            tracking: self.tracking / n,
            detection: self.detection / n,
            masks: self.masks / n,
            mapping: self.mapping / n,
            flow: self.flow / n,
            items: self.items / n,
            humans: self.humans / n,
        })
    }
}

/// One processed frame's time per stage (`stages.svg`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct FrameStages {
    /// The frame's timestamp, seconds.
    pub timestamp_s: f64,
    /// Milliseconds per stage on this frame.
    pub ms: StageMs,
}

impl StageMs {
    /// The time `after` adds to `before` (cumulative pipeline times), with `io_ms` of loading.
    fn between(before: &crate::StageTimes, after: &crate::StageTimes, io_ms: f64) -> Self {
        Self {
            io: io_ms,
            tracking: after.tracking_ms - before.tracking_ms,
            detection: after.detection_ms - before.detection_ms,
            masks: after.masks_ms - before.masks_ms,
            mapping: after.mapping_ms - before.mapping_ms,
            flow: after.flow_ms - before.flow_ms,
            items: after.items_ms - before.items_ms,
            humans: after.humans_ms - before.humans_ms,
        }
    }
}

/// The human stage of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HumansSummary {
    /// Humans mapped.
    pub count: usize,
    /// Frames with a human state, over all humans.
    pub states: usize,
    /// Human-stage time per frame that had a human, ms.
    pub ms_per_human_frame: f64,
    /// Gaussians per human.
    pub gaussians: Vec<usize>,
    /// Mean PSNR of the human regions on the frames left out of the appearance optimisation
    /// (`[humans] optimize_every` > 1), dB; `None` when none was.
    #[serde(default)]
    pub held_out_psnr_db: Option<f64>,
    /// The deformation network's parameters and multiply–adds per Gaussian (`None`: off).
    pub mlp: Option<MlpSummary>,
}

/// What stage 2 (`tracking.stage_two`) did over a run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTwoSummary {
    /// Frames it ran on.
    pub alignments: usize,
    /// Frames that kept its pose.
    pub kept: usize,
    /// Frames that kept stage 1's pose because stage 2 failed the inlier check.
    pub failed_inlier_check: usize,
    /// Frames that kept stage 1's pose because stage 2 moved the camera beyond
    /// `tracking.stage_two_max_correction_m` / `_rad`.
    pub beyond_correction_limit: usize,
    /// Median over the kept frames of how far stage 2 moved the camera off stage 1's pose, m
    /// (`None` when none was kept).
    pub kept_median_correction_m: Option<f64>,
    /// … and of the angle it turned it by, radians.
    pub kept_median_correction_rad: Option<f64>,
}

/// Stage 2's outcomes, counted as the run goes (saved in checkpoints).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct StageTwoTally {
    failed_inlier_check: usize,
    beyond_correction_limit: usize,
    /// The kept frames' corrections: translation (m), angle (rad).
    kept: Vec<(f64, f64)>,
}

impl StageTwoTally {
    fn record(&mut self, report: &StageTwoReport) {
        match report.outcome {
            StageTwoOutcome::Kept => self.kept.push((report.correction_m, report.correction_rad)),
            StageTwoOutcome::FailedInlierCheck => self.failed_inlier_check += 1,
            StageTwoOutcome::BeyondCorrectionLimit => self.beyond_correction_limit += 1,
        }
    }

    /// `None` when stage 2 never ran.
    fn summary(&self) -> Option<StageTwoSummary> {
        let alignments = self.kept.len() + self.failed_inlier_check + self.beyond_correction_limit;
        let median = |part: fn(&(f64, f64)) -> f64| {
            let mut v: Vec<f64> = self.kept.iter().map(part).collect();
            v.sort_by(f64::total_cmp);
            let n = v.len();
            (n > 0).then(|| {
                if n % 2 == 1 {
                    v[n / 2]
                } else {
                    0.5 * (v[n / 2 - 1] + v[n / 2])
                }
            })
        };
        (alignments > 0).then(|| StageTwoSummary {
            alignments,
            kept: self.kept.len(),
            failed_inlier_check: self.failed_inlier_check,
            beyond_correction_limit: self.beyond_correction_limit,
            kept_median_correction_m: median(|c| c.0),
            kept_median_correction_rad: median(|c| c.1),
        })
    }
}

/// The deformation network's size.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MlpSummary {
    /// Hidden layers.
    pub depth: usize,
    /// Units per hidden layer.
    pub width: usize,
    /// Parameters.
    pub parameters: usize,
    /// Multiply–adds per Gaussian and forward pass.
    pub flops_per_gaussian: usize,
}

fn humans_summary(pipeline: &Pipeline) -> Option<HumansSummary> {
    let cfg = pipeline.config().humans;
    if !cfg.enabled {
        return None;
    }
    let humans = pipeline.humans().humans();
    let states: usize = humans.iter().map(|h| h.states.len()).sum();
    Some(HumansSummary {
        count: humans.len(),
        states,
        ms_per_human_frame: pipeline.times.humans_ms / states.max(1) as f64,
        gaussians: humans.iter().map(|h| h.gaussian_count()).collect(),
        held_out_psnr_db: {
            let held: Vec<f64> = humans
                .iter()
                .flat_map(|h| h.states.iter().filter_map(|s| s.held_out_psnr_db))
                .collect();
            (!held.is_empty()).then(|| held.iter().sum::<f64>() / held.len() as f64)
        },
        mlp: humans
            .first()
            .and_then(|h| h.mlp_size())
            .map(|(parameters, flops_per_gaussian)| MlpSummary {
                depth: cfg.mlp.depth,
                width: cfg.mlp.width,
                parameters,
                flops_per_gaussian,
            }),
    })
}

/// One closed loop.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopSummary {
    /// The older local map the loop was closed with.
    pub reference: usize,
    /// The newest local map.
    pub newest: usize,
    /// Overlap fraction that selected the candidate.
    pub overlap: f32,
    /// Fit fraction after the alignment.
    pub fit: f32,
    /// Size of the measured correction, metres.
    pub correction_m: f64,
    /// … and degrees.
    pub correction_deg: f64,
}

/// What a run did and how well, as written to `summary.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunSummary {
    /// Whether the run is going, finished, interrupted or failed.
    pub status: RunStatus,
    /// The error that ended a `failed` run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The source's name.
    pub sequence: String,
    /// The rasterizer (`cpu`, `wgpu`).
    pub backend: String,
    /// Frames the run selected (after stride and `max_frames`).
    pub frames_total: usize,
    /// Frames processed (skipped ones not counted).
    #[serde(alias = "frames")]
    pub frames_done: usize,
    /// Frames the source could not load, left out of the trajectory.
    #[serde(default)]
    pub skipped_frames: Vec<SkippedFrame>,
    /// Blacked-out frames: no valid depth (no pose) or no image content (depth-only
    /// tracking, not mapped).
    #[serde(default)]
    pub blackout_frames: Vec<BlackoutFrame>,
    /// Frames whose tracking failed.
    pub tracking_failures: usize,
    /// Wall-clock time of the frame loop, seconds.
    pub wall_s: f64,
    /// Frames per second.
    pub fps: f64,
    /// Time per stage, summed over the run.
    pub stage_ms: StageMs,
    /// Time per stage and processed frame (`stage_ms` over `frames_done`), as papers report
    /// it; `None` before the first frame.
    #[serde(default)]
    pub stage_ms_per_frame: Option<StageMs>,
    /// Peak resident memory (Linux), MiB.
    pub peak_rss_mib: Option<f64>,
    /// Gaussians in the background map.
    pub gaussians: usize,
    /// Rigid items found (`objects/<id>.txt`).
    #[serde(default)]
    pub items: usize,
    /// The humans (`humans/<id>.txt`), when `[humans]` is on.
    #[serde(default)]
    pub humans: Option<HumansSummary>,
    /// Local maps.
    pub local_maps: usize,
    /// Loops closed.
    pub loops_closed: Vec<LoopSummary>,
    /// Keyframes over all local maps.
    pub keyframes: usize,
    /// Mean keyframe PSNR of the background map over all pixels, dB.
    pub keyframe_psnr_db: Option<f64>,
    /// … over the static pixels only, dB.
    pub keyframe_psnr_static_db: Option<f64>,
    /// Mean fraction of the pixels marked dynamic.
    pub dynamic_fraction: f64,
    /// Mean fraction of the pixels that saw through the map (neither tracked nor mapped, not
    /// counted as dynamic: [`FrameReport::behind_fraction`]).
    #[serde(default)]
    pub behind_fraction: f64,
    /// Mean fraction of the pixels in thin bands in front of the map along its depth edges
    /// (left out as those behind it: [`FrameReport::edge_fraction`]).
    #[serde(default)]
    pub edge_fraction: f64,
    /// Background Gaussians removed as ghosts of something that moved, over the run.
    #[serde(default)]
    pub ghosts_removed: usize,
    /// What stage 2 did, when it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage_two: Option<StageTwoSummary>,
    /// ATE against the ground truth ([`ATE_CONVENTION`]), when the source has one.
    pub ate: Option<AteSummary>,
}

/// A finished (or interrupted) run: the pipeline (trajectory, maps) and its summary.
pub struct Run {
    /// The pipeline after the last frame.
    pub pipeline: Pipeline,
    /// What happened.
    pub summary: RunSummary,
}

/// Runs `pipeline` over the frames of `source` that `opts` selects, calling `on_frame` after
/// each, and summarises the run (ATE when the source has ground truth). `on_frame` returning
/// [`ControlFlow::Break`] ends the run after that frame with status `interrupted`.
///
/// With [`RunOptions::results`] the run folder is kept current as the run goes, and is
/// complete whatever ends the run: after an error it holds the poses, map and summary (status
/// `failed`, with the error) of the frames before it, and the error is then returned.
///
/// # Errors
/// [`Error::Invalid`] when the options select no frame, [`Error::Frame`] naming the frame a
/// source could not load ([`BadFramePolicy::Stop`]), render errors, [`Error::Io`] for the run
/// folder, and [`Error::Metric`] when a complete trajectory cannot be scored against the
/// ground truth.
pub fn run<S: FrameSource>(
    mut pipeline: Pipeline,
    source: &S,
    opts: &RunOptions,
    on_frame: &mut dyn FnMut(&FrameProgress<'_>) -> ControlFlow<()>,
) -> Result<Run> {
    if opts.stride == 0 {
        return Err(Error::Invalid("the stride must be at least 1".into()));
    }
    let indices: Vec<usize> = (0..source.len())
        .step_by(opts.stride)
        .take(opts.max_frames.unwrap_or(usize::MAX))
        .collect();
    if indices.is_empty() {
        return Err(Error::Invalid(format!(
            "no frames to process ({} in {}, stride {}, at most {:?})",
            source.len(),
            source.name(),
            opts.stride,
            opts.max_frames
        )));
    }
    let mut masks = opts
        .save_masks
        .as_deref()
        .map(MaskWriter::create)
        .transpose()?;
    let mut log = opts
        .log
        .as_deref()
        .map(|p| McapLog::create(p, opts.log_map_every))
        .transpose()?;
    let mut tally = Tally::new(source.name(), pipeline.backend_name(), indices.len());
    if opts.resume {
        let dir = opts.results.as_deref().ok_or_else(|| {
            Error::Invalid("resuming needs the run folder (RunOptions::results)".into())
        })?;
        tally = resume(&mut pipeline, source, opts, dir, masks.as_mut())?;
    }
    let mut folder = opts
        .results
        .as_deref()
        .map(|d| RunFolder::start(d, pipeline.trajectory()))
        .transpose()?;
    if let Some(f) = &mut folder {
        f.write_summary(&tally.summary(&pipeline, RunStatus::Running))?;
    }
    let ended = frame_loop(
        &mut pipeline,
        source,
        opts,
        &indices,
        &mut tally,
        &mut Writers {
            folder: folder.as_mut(),
            masks: masks.as_mut(),
            log: log.as_mut(),
        },
        on_frame,
    );
    let status = match &ended {
        Ok(s) => *s,
        Err(_) => RunStatus::Failed,
    };
    let finished = finish(&mut pipeline, source, &tally, status, ended.as_ref().err());
    // Whatever ended the run, what it has is written before any error is returned; a write
    // error after a failed frame must not hide the failure.
    let written = match (&finished, folder) {
        (Ok(summary), Some(f)) => {
            f.finish(&pipeline, summary, source.groundtruth(), &tally.per_frame)
        }
        _ => Ok(()),
    };
    let masks_written = masks.map_or(Ok(()), MaskWriter::finish);
    let log_written = log.map_or(Ok(()), |l| l.finish(&pipeline));
    ended?;
    let summary = finished?;
    written?;
    masks_written?;
    log_written?;
    Ok(Run { pipeline, summary })
}

/// The run's files, written per frame.
struct Writers<'a> {
    folder: Option<&'a mut RunFolder>,
    masks: Option<&'a mut MaskWriter>,
    log: Option<&'a mut McapLog>,
}

/// Handles the selected frames until the last, an interrupt or an error.
fn frame_loop<S: FrameSource>(
    pipeline: &mut Pipeline,
    source: &S,
    opts: &RunOptions,
    indices: &[usize],
    tally: &mut Tally,
    out: &mut Writers<'_>,
    on_frame: &mut dyn FnMut(&FrameProgress<'_>) -> ControlFlow<()>,
) -> Result<RunStatus> {
    let mut keyframes = 0;
    for (n, &i) in indices.iter().enumerate().skip(tally.handled) {
        let t = Instant::now();
        let loaded = source.frame(i).map_err(|e| Error::Frame {
            source_name: source.name(),
            index: i,
            error: Box::new(e),
        });
        let io_ms = t.elapsed().as_secs_f64() * 1e3;
        tally.io_ms += io_ms;
        let outcome = match loaded {
            Ok(frame) => {
                let timestamp_s = frame.timestamp_s;
                // The log shows the input beside what became of it.
                let input = out.log.is_some().then(|| frame.clone());
                let before = pipeline.times;
                let report = pipeline.process(frame)?;
                tally.per_frame.push(FrameStages {
                    timestamp_s,
                    ms: StageMs::between(&before, &pipeline.times, io_ms),
                });
                if let (Some(log), Some(input)) = (out.log.as_deref_mut(), &input) {
                    log.log_frame(input, pipeline, &report)?;
                }
                tally.record(i, &report);
                keyframes += usize::from(report.keyframe);
                if let (Some(f), Some(pose)) = (out.folder.as_deref_mut(), &report.pose) {
                    f.append_pose(timestamp_s, pose)?;
                }
                if let Some(m) = out.masks.as_deref_mut() {
                    m.write(
                        timestamp_s,
                        pipeline.latest_dynamic_mask(),
                        pipeline.latest_instances(),
                    )?;
                }
                FrameOutcome::Processed(report)
            }
            Err(e) if opts.on_bad_frame == BadFramePolicy::Skip => {
                tally.skipped.push(SkippedFrame {
                    index: i,
                    reason: e.to_string(),
                });
                FrameOutcome::Skipped(tally.skipped.last().expect("just pushed"))
            }
            Err(e) => return Err(e),
        };
        let flow = on_frame(&FrameProgress {
            processed: n + 1,
            total: indices.len(),
            fps: tally.fps(),
            index: i,
            outcome,
        });
        tally.handled = n + 1;
        if let (Some(f), Some(dir)) = (out.folder.as_deref_mut(), opts.results.as_deref()) {
            f.write_summary(&tally.summary(pipeline, RunStatus::Running))?;
            let due = opts.checkpoint_every > 0 && keyframes >= opts.checkpoint_every;
            if due || (flow.is_break() && opts.checkpoint_every > 0) {
                keyframes = 0;
                checkpoint(pipeline, opts, tally, out.masks.as_deref()).save(dir)?;
            }
        }
        if flow.is_break() {
            return Ok(RunStatus::Interrupted);
        }
    }
    // The last state, which `pgslam render` (`SavedRun`) reads the maps from.
    if let Some(dir) = opts.results.as_deref()
        && opts.checkpoint_every > 0
    {
        checkpoint(pipeline, opts, tally, out.masks.as_deref()).save(dir)?;
    }
    Ok(RunStatus::Complete)
}

/// The run as it stands after `tally.handled` frames.
fn checkpoint(
    pipeline: &Pipeline,
    opts: &RunOptions,
    tally: &Tally,
    masks: Option<&MaskWriter>,
) -> Checkpoint {
    Checkpoint {
        sequence: tally.sequence.clone(),
        config: *pipeline.config(),
        stride: opts.stride,
        max_frames: opts.max_frames,
        handled: tally.handled,
        // The loop's time so far, which the resumed session adds its own to.
        tally: Tally {
            earlier_s: tally.wall_s(),
            ..tally.clone()
        },
        pipeline: pipeline.state(),
        times: pipeline.times,
        mask_classes: masks.map(|m| m.classes().clone()),
    }
}

/// Takes up the checkpoint in `dir`: the pipeline's state, the tallies and the masks'
/// classes, after checking that it belongs to this run.
fn resume<S: FrameSource>(
    pipeline: &mut Pipeline,
    source: &S,
    opts: &RunOptions,
    dir: &std::path::Path,
    masks: Option<&mut MaskWriter>,
) -> Result<Tally> {
    let ck = Checkpoint::load(dir)?;
    let mismatch = |what: String| Error::Checkpoint {
        path: dir.join(crate::checkpoint::FILE),
        reason: format!("belongs to another run: {what}"),
    };
    if ck.sequence != source.name() {
        return Err(mismatch(format!(
            "it is of sequence {}, not {}",
            ck.sequence,
            source.name()
        )));
    }
    if ck.config != *pipeline.config() {
        return Err(mismatch(
            "its configuration differs (resume with the run's own config.toml)".into(),
        ));
    }
    if (ck.stride, ck.max_frames) != (opts.stride, opts.max_frames) {
        return Err(mismatch(format!(
            "it was made with stride {} and max frames {:?}",
            ck.stride, ck.max_frames
        )));
    }
    if ck.mask_classes.is_some() != masks.is_some() {
        return Err(mismatch(
            "saving masks (--save-masks) must be as in the run".into(),
        ));
    }
    pipeline.restore(ck.pipeline, ck.times);
    if let (Some(m), Some(classes)) = (masks, ck.mask_classes) {
        m.resume(classes);
    }
    let mut tally = ck.tally;
    tally.start = Instant::now();
    Ok(tally)
}

/// The final summary: ATE and keyframe PSNR added to the tally. A complete run must be
/// scorable; an interrupted or failed one is scored where it can be, its partial trajectory
/// being worth a figure but not another error.
fn finish<S: FrameSource>(
    pipeline: &mut Pipeline,
    source: &S,
    tally: &Tally,
    status: RunStatus,
    error: Option<&Error>,
) -> Result<RunSummary> {
    let mut summary = tally.summary(pipeline, status);
    summary.error = error.map(ToString::to_string);
    let complete = status == RunStatus::Complete;
    if let Some(gt) = source.groundtruth()
        && !pipeline.trajectory().is_empty()
    {
        match eval::ate(gt, pipeline.trajectory(), &ATE_CONVENTION) {
            Ok(a) => summary.ate = Some(ate_summary(&a)),
            Err(e) if complete => return Err(e.into()),
            Err(_) => {}
        }
    }
    match pipeline.keyframe_psnr() {
        Ok(psnr) => {
            summary.keyframe_psnr_db = psnr.map(|p: KeyframePsnr| p.mean_db);
            summary.keyframe_psnr_static_db = psnr.and_then(|p| p.static_mean_db);
        }
        Err(e) if complete => return Err(e),
        Err(_) => {}
    }
    Ok(summary)
}

/// Running totals of the frame loop (saved in checkpoints).
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct Tally {
    sequence: String,
    backend: String,
    total: usize,
    /// Selected frames handled so far (processed or skipped).
    handled: usize,
    /// When this session of the run began; earlier sessions' time is in `earlier_s`.
    #[serde(skip, default = "Instant::now")]
    start: Instant,
    earlier_s: f64,
    io_ms: f64,
    done: usize,
    failures: usize,
    dynamic_sum: f64,
    #[serde(default)]
    behind_sum: f64,
    #[serde(default)]
    edge_sum: f64,
    ghosts: usize,
    #[serde(default)]
    stage_two: StageTwoTally,
    skipped: Vec<SkippedFrame>,
    blackouts: Vec<BlackoutFrame>,
    /// Each processed frame's time per stage.
    pub(crate) per_frame: Vec<FrameStages>,
}

impl Tally {
    fn new(sequence: String, backend: &'static str, total: usize) -> Self {
        Self {
            sequence,
            backend: backend.into(),
            total,
            handled: 0,
            start: Instant::now(),
            earlier_s: 0.0,
            io_ms: 0.0,
            done: 0,
            failures: 0,
            dynamic_sum: 0.0,
            behind_sum: 0.0,
            edge_sum: 0.0,
            ghosts: 0,
            stage_two: StageTwoTally::default(),
            skipped: Vec::new(),
            blackouts: Vec::new(),
            per_frame: Vec::new(),
        }
    }

    fn record(&mut self, index: usize, report: &FrameReport) {
        self.done += 1;
        // A frame without a pose did not fail tracking: there was nothing to track.
        self.failures += usize::from(!report.tracked && report.pose.is_some());
        if let Some(kind) = report.blackout {
            self.blackouts.push(BlackoutFrame { index, kind });
        }
        self.dynamic_sum += report.dynamic_fraction;
        self.behind_sum += report.behind_fraction;
        self.edge_sum += report.edge_fraction;
        self.ghosts += report.ghosts_removed;
        if let Some(s) = &report.stage_two {
            self.stage_two.record(s);
        }
    }

    /// Wall-clock time of the frame loop over all sessions of the run, seconds.
    fn wall_s(&self) -> f64 {
        self.earlier_s + self.start.elapsed().as_secs_f64()
    }

    fn fps(&self) -> f64 {
        self.handled as f64 / self.wall_s().max(1e-9)
    }

    /// The summary so far, without the figures that need the finished run (ATE, PSNR).
    fn summary(&self, pipeline: &Pipeline, status: RunStatus) -> RunSummary {
        let stage_ms = StageMs {
            io: self.io_ms,
            tracking: pipeline.times.tracking_ms,
            detection: pipeline.times.detection_ms,
            masks: pipeline.times.masks_ms,
            mapping: pipeline.times.mapping_ms,
            flow: pipeline.times.flow_ms,
            items: pipeline.times.items_ms,
            humans: pipeline.times.humans_ms,
        };
        let wall_s = self.wall_s();
        RunSummary {
            status,
            error: None,
            sequence: self.sequence.clone(),
            backend: self.backend.clone(),
            frames_total: self.total,
            frames_done: self.done,
            skipped_frames: self.skipped.clone(),
            blackout_frames: self.blackouts.clone(),
            tracking_failures: self.failures,
            wall_s,
            fps: self.done as f64 / wall_s.max(1e-9),
            stage_ms,
            stage_ms_per_frame: stage_ms.per_frame(self.done),
            items: pipeline.items().len(),
            humans: humans_summary(pipeline),
            peak_rss_mib: peak_rss_mib(),
            gaussians: pipeline.local_maps().map(|m| m.cloud.len()).sum(),
            local_maps: pipeline.local_maps().count(),
            loops_closed: pipeline.loops().iter().map(loop_summary).collect(),
            keyframes: pipeline.local_maps().map(|m| m.keyframes.len()).sum(),
            keyframe_psnr_db: None,
            keyframe_psnr_static_db: None,
            dynamic_fraction: self.dynamic_sum / self.done.max(1) as f64,
            behind_fraction: self.behind_sum / self.done.max(1) as f64,
            edge_fraction: self.edge_sum / self.done.max(1) as f64,
            ghosts_removed: self.ghosts,
            stage_two: self.stage_two.summary(),
            ate: None,
        }
    }
}

fn ate_summary(a: &eval::Ate) -> AteSummary {
    AteSummary {
        convention: "TUM evaluate_ate.py: SE(3) alignment, one-to-one association within 0.02 s"
            .into(),
        pairs: a.stats.pairs,
        rmse_m: a.stats.rmse,
        mean_m: a.stats.mean,
        std_m: a.stats.std,
        max_m: a.stats.max,
    }
}

fn loop_summary(l: &mapping_bg::LoopClosure) -> LoopSummary {
    LoopSummary {
        reference: l.reference,
        newest: l.reference + l.corrections.len(),
        overlap: l.overlap,
        fit: l.fit,
        correction_m: l.measured.translation.length(),
        correction_deg: l.measured.angle_rad().to_degrees(),
    }
}

fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_two_counts_each_outcome_and_the_kept_corrections_median() {
        let mut tally = StageTwoTally::default();
        assert_eq!(tally.summary(), None, "no stage 2, no summary");
        let report = |outcome, correction_m, correction_rad| StageTwoReport {
            outcome,
            correction_m,
            correction_rad,
        };
        for r in [
            report(StageTwoOutcome::Kept, 0.004, 0.002),
            report(StageTwoOutcome::BeyondCorrectionLimit, 0.08, 0.01),
            report(StageTwoOutcome::Kept, 0.001, 0.003),
            report(StageTwoOutcome::FailedInlierCheck, 0.0, 0.0),
            report(StageTwoOutcome::Kept, 0.002, 0.001),
            report(StageTwoOutcome::Kept, 0.010, 0.004),
        ] {
            tally.record(&r);
        }
        let s = tally.summary().unwrap();
        assert_eq!(
            (
                s.alignments,
                s.kept,
                s.failed_inlier_check,
                s.beyond_correction_limit
            ),
            (6, 4, 1, 1)
        );
        // The rejected results' corrections do not count: the kept are 1, 2, 4 and 10 mm.
        assert!((s.kept_median_correction_m.unwrap() - 0.003).abs() < 1e-12);
        assert!((s.kept_median_correction_rad.unwrap() - 0.0025).abs() < 1e-12);
    }

    #[test]
    fn the_convention_is_the_one_the_summary_names() {
        assert_eq!(ATE_CONVENTION.association, eval::Association::Tum);
        assert_eq!(ATE_CONVENTION.alignment, eval::AlignmentMode::Se3);
        assert!((ATE_CONVENTION.max_difference_s - 0.02).abs() < 1e-12);
    }

    #[test]
    fn the_time_per_frame_is_each_stages_sum_over_the_frames_done() {
        let sum = StageMs {
            io: 4.0,
            tracking: 40.0,
            detection: 8.0,
            masks: 12.0,
            mapping: 20.0,
            flow: 2.0,
            items: 6.0,
            humans: 10.0,
        };
        let per = sum.per_frame(4).unwrap();
        assert_eq!(
            [per.io, per.tracking, per.detection, per.masks],
            [1.0, 10.0, 2.0, 3.0]
        );
        assert_eq!(
            [per.mapping, per.flow, per.items, per.humans],
            [5.0, 0.5, 1.5, 2.5]
        );
        assert_eq!(sum.per_frame(0), None, "no frame, no mean");
    }
}
