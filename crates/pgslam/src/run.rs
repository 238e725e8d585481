//! The one run loop: frames from any [`FrameSource`] through a [`Pipeline`], with a typed
//! [`RunSummary`]. `pgslam run` and `cargo xtask eval` (through the binary) both use it.

use std::path::PathBuf;
use std::time::Instant;

use datasets::FrameSource;
use eval::AteOptions;

use crate::masks_out::MaskWriter;
use crate::pipeline::KeyframePsnr;
use crate::{Error, FrameReport, Pipeline, Result};

/// Which frames of the source a run processes, and what it writes per frame.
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
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            stride: 1,
            max_frames: None,
            save_masks: None,
        }
    }
}

/// One processed frame, as a progress callback sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameProgress {
    /// Frames processed so far, this one included.
    pub processed: usize,
    /// Frames the run will process.
    pub total: usize,
    /// Frames per second so far.
    pub fps: f64,
    /// What happened to this frame.
    pub report: FrameReport,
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
    /// The source's name.
    pub sequence: String,
    /// The rasterizer (`cpu`, `wgpu`).
    pub backend: String,
    /// Frames processed.
    pub frames: usize,
    /// Frames whose tracking failed.
    pub tracking_failures: usize,
    /// Wall-clock time of the frame loop, seconds.
    pub wall_s: f64,
    /// Frames per second.
    pub fps: f64,
    /// Time per stage.
    pub stage_ms: StageMs,
    /// Peak resident memory (Linux), MiB.
    pub peak_rss_mib: Option<f64>,
    /// Gaussians in the background map.
    pub gaussians: usize,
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
    /// Background Gaussians removed as ghosts of something that moved, over the run.
    #[serde(default)]
    pub ghosts_removed: usize,
    /// ATE against the ground truth ([`ATE_CONVENTION`]), when the source has one.
    pub ate: Option<AteSummary>,
}

/// A finished run: the pipeline (trajectory, maps) and its summary.
pub struct Run {
    /// The pipeline after the last frame.
    pub pipeline: Pipeline,
    /// What happened.
    pub summary: RunSummary,
}

/// Runs `pipeline` over the frames of `source` that `opts` selects, calling `on_frame` after
/// each, and summarises the run (ATE when the source has ground truth).
///
/// # Errors
/// [`Error::Invalid`] when the options select no frame, [`Error::Frame`] naming the frame a
/// source could not load, render errors, and [`Error::Metric`] when the trajectory cannot be
/// scored against the ground truth.
pub fn run<S: FrameSource>(
    mut pipeline: Pipeline,
    source: &S,
    opts: &RunOptions,
    on_frame: &mut dyn FnMut(&FrameProgress),
) -> Result<Run> {
    let mut masks = opts
        .save_masks
        .as_deref()
        .map(MaskWriter::create)
        .transpose()?;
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
    let start = Instant::now();
    let (mut io_ms, mut failures, mut dynamic_sum, mut ghosts) = (0.0, 0usize, 0.0, 0usize);
    for (n, &i) in indices.iter().enumerate() {
        let t = Instant::now();
        let frame = source.frame(i).map_err(|e| Error::Frame {
            source_name: source.name(),
            index: i,
            source: Box::new(e),
        })?;
        io_ms += t.elapsed().as_secs_f64() * 1e3;
        let timestamp_s = frame.timestamp_s;
        let report = pipeline.process(frame)?;
        failures += usize::from(!report.tracked);
        dynamic_sum += report.dynamic_fraction;
        ghosts += report.ghosts_removed;
        if let Some(m) = &mut masks {
            m.write(
                timestamp_s,
                pipeline.latest_dynamic_mask(),
                pipeline.latest_instances(),
            )?;
        }
        on_frame(&FrameProgress {
            processed: n + 1,
            total: indices.len(),
            fps: (n + 1) as f64 / start.elapsed().as_secs_f64(),
            report,
        });
    }
    let wall_s = start.elapsed().as_secs_f64();
    let ate = match source.groundtruth() {
        Some(gt) => Some(ate_summary(&eval::ate(
            gt,
            pipeline.trajectory(),
            &ATE_CONVENTION,
        )?)),
        None => None,
    };
    if let Some(m) = masks {
        m.finish()?;
    }
    let psnr = pipeline.keyframe_psnr()?;
    let summary = RunSummary {
        sequence: source.name(),
        backend: pipeline.backend_name().into(),
        frames: indices.len(),
        tracking_failures: failures,
        wall_s,
        fps: indices.len() as f64 / wall_s,
        stage_ms: StageMs {
            io: io_ms,
            tracking: pipeline.times.tracking_ms,
            detection: pipeline.times.detection_ms,
            masks: pipeline.times.masks_ms,
            mapping: pipeline.times.mapping_ms,
        },
        peak_rss_mib: peak_rss_mib(),
        gaussians: pipeline.local_maps().map(|m| m.cloud.len()).sum(),
        local_maps: pipeline.local_maps().count(),
        loops_closed: pipeline.loops().iter().map(loop_summary).collect(),
        keyframes: pipeline.local_maps().map(|m| m.keyframes.len()).sum(),
        keyframe_psnr_db: psnr.map(|p: KeyframePsnr| p.mean_db),
        keyframe_psnr_static_db: psnr.map(|p| p.static_mean_db),
        dynamic_fraction: dynamic_sum / indices.len() as f64,
        ghosts_removed: ghosts,
        ate,
    };
    Ok(Run { pipeline, summary })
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
    fn the_convention_is_the_one_the_summary_names() {
        assert_eq!(ATE_CONVENTION.association, eval::Association::Tum);
        assert_eq!(ATE_CONVENTION.alignment, eval::AlignmentMode::Se3);
        assert!((ATE_CONVENTION.max_difference_s - 0.02).abs() < 1e-12);
    }
}
