//! The result files of a run: `trajectory.txt` (TUM), `map.ply` (3DGS layout), `summary.json`,
//! the resolved `config.toml`, and per rigid item `objects/<id>.txt` (TUM, `world_from_item`
//! in the frame of `trajectory.txt`) and `objects/<id>.ply` (its Gaussians at its last pose).
//!
//! While a run goes ([`RunFolder`]) `trajectory.txt` gains each frame's pose as estimated
//! online, flushed, and `summary.json` says `running`; when the run ends the trajectory is
//! replaced by the corrected one (local-map alignment and loop closure move earlier poses) and
//! the map and final summary are written. Every replacement is written to `NAME.tmp` and
//! renamed, so a file is never seen half written.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{Error, Pipeline, PipelineConfig, Result, Run, RunSummary};

/// What a run writes into its folder (files and the `--save-masks` folder); `NAME.tmp` of
/// each may be left by a run that was killed.
const RUN_ENTRIES: [&str; 11] = [
    "config.toml",
    "summary.json",
    "trajectory.txt",
    "map.ply",
    "masks",
    "objects",
    "humans",
    "trajectory.svg",
    "stages.svg",
    "keyframes.json",
    crate::checkpoint::FILE,
];

/// What each file or folder of a run folder is, in the order [`outputs`] lists them.
const DESCRIPTIONS: [(&str, &str); 11] = [
    (
        "trajectory.txt",
        "camera poses (world_from_camera), TUM format",
    ),
    ("map.ply", "background Gaussians, 3DGS PLY"),
    (
        "objects",
        "rigid items: <id>.txt trajectories (TUM), <id>.ply Gaussians",
    ),
    (
        "humans",
        "humans: <id>.txt root (pelvis) trajectories (TUM), <id>.jsonl body states, <id>.ply Gaussians",
    ),
    ("summary.json", "status, ATE, fps, time per stage, PSNR"),
    ("config.toml", "every setting of the run"),
    (
        "trajectory.svg",
        "camera path from above with the ground truth and the error over time",
    ),
    ("stages.svg", "time per stage on every frame"),
    (
        "masks",
        "per-frame dynamic pixels and instance ids (--save-masks)",
    ),
    (
        "keyframes.json",
        "re-rendered keyframes' PSNR/SSIM (pgslam render --keyframes)",
    ),
    (
        crate::checkpoint::FILE,
        "run state for --resume and pgslam render",
    ),
];

/// The result files and folders present in the run folder `dir`, each with what it is.
pub fn outputs(dir: &Path) -> Vec<(PathBuf, &'static str)> {
    DESCRIPTIONS
        .iter()
        .map(|&(name, what)| (dir.join(name), what))
        .filter(|(path, _)| path.exists())
        .collect()
}

fn is_run_entry(name: &str) -> bool {
    let base = name.strip_suffix(".tmp").unwrap_or(name);
    RUN_ENTRIES.contains(&base)
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `path` through `NAME.tmp` and a rename.
pub(crate) fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    write(&tmp)?;
    std::fs::rename(&tmp, path).map_err(io_error(path))
}

/// A run folder kept current while the run goes (see the module docs).
pub(crate) struct RunFolder {
    dir: PathBuf,
    trajectory: std::fs::File,
}

impl RunFolder {
    /// Creates `dir` and a `trajectory.txt` holding `so_far` (empty for a new run; a resumed
    /// run's poses at its checkpoint).
    pub(crate) fn start(dir: &Path, so_far: &datasets::Trajectory) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let path = dir.join("trajectory.txt");
        let mut trajectory = std::fs::File::create(&path).map_err(io_error(&path))?;
        trajectory
            .write_all(so_far.to_tum().as_bytes())
            .map_err(io_error(&path))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            trajectory,
        })
    }

    /// Appends one frame's pose and flushes it to the file.
    pub(crate) fn append_pose(&mut self, timestamp_s: f64, pose: &splat_core::Pose) -> Result<()> {
        let path = self.dir.join("trajectory.txt");
        self.trajectory
            .write_all(datasets::tum_line(timestamp_s, pose).as_bytes())
            .and_then(|()| self.trajectory.flush())
            .map_err(io_error(&path))
    }

    /// Replaces `summary.json`.
    pub(crate) fn write_summary(&self, summary: &RunSummary) -> Result<()> {
        write_summary(&self.dir, summary)
    }

    /// The final files: corrected trajectory, map, summary.
    pub(crate) fn finish(
        self,
        pipeline: &Pipeline,
        summary: &RunSummary,
        reference: Option<&datasets::Trajectory>,
        stages: &[crate::run::FrameStages],
    ) -> Result<()> {
        drop(self.trajectory);
        write_atomic(&self.dir.join("trajectory.svg"), |tmp| {
            crate::plots::trajectory(tmp, pipeline.trajectory(), reference)
        })?;
        write_atomic(&self.dir.join("stages.svg"), |tmp| {
            crate::plots::stages(tmp, stages)
        })?;
        write_files(&self.dir, pipeline, summary)
    }
}

fn write_summary(dir: &Path, summary: &RunSummary) -> Result<()> {
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
    write_atomic(&path, |tmp| {
        std::fs::write(tmp, &json).map_err(io_error(tmp))
    })
}

fn write_files(dir: &Path, pipeline: &Pipeline, summary: &RunSummary) -> Result<()> {
    write_atomic(&dir.join("trajectory.txt"), |tmp| {
        Ok(pipeline.trajectory().write_tum(tmp)?)
    })?;
    write_cloud(&dir.join("map.ply"), &pipeline.background())?;
    write_items(dir, pipeline)?;
    write_humans(dir, pipeline)?;
    // The summary last: once it says the run ended, the other files are there.
    write_summary(dir, summary)
}

/// A Gaussian cloud as a standard 3DGS PLY, written atomically.
fn write_cloud(path: &Path, cloud: &splat_core::GaussianCloud) -> Result<()> {
    write_atomic(path, |tmp| {
        Ok(splat_core::ply::write_ply(
            tmp,
            cloud,
            splat_core::ply::PlyLayout::Standard,
        )?)
    })
}

/// `objects/<id>.txt` and `objects/<id>.ply` of every rigid item (none: no folder).
fn write_items(dir: &Path, pipeline: &Pipeline) -> Result<()> {
    if pipeline.items().is_empty() {
        return Ok(());
    }
    let objects = dir.join("objects");
    std::fs::create_dir_all(&objects).map_err(io_error(&objects))?;
    for item in pipeline.items() {
        let mut trajectory = datasets::Trajectory::default();
        for &(t, pose) in &item.trajectory {
            trajectory.push(t, pose);
        }
        write_atomic(&objects.join(format!("{}.txt", item.id)), |tmp| {
            Ok(trajectory.write_tum(tmp)?)
        })?;
        let last = item.trajectory.last().map_or(0.0, |(t, _)| *t);
        let cloud = item.cloud_at(last).expect("an item has a pose");
        write_cloud(&objects.join(format!("{}.ply", item.id)), &cloud)?;
    }
    Ok(())
}

/// `humans/<id>.txt` (the root joint, world_from_root, at each frame the person was fitted
/// in; TUM format, the world of `trajectory.txt`), `humans/<id>.jsonl` (the body state per
/// frame) and `humans/<id>.ply` (the Gaussians at the last state); no humans: no folder.
fn write_humans(dir: &Path, pipeline: &Pipeline) -> Result<()> {
    let humans = pipeline.humans();
    if humans.humans().is_empty() {
        return Ok(());
    }
    let folder = dir.join("humans");
    std::fs::create_dir_all(&folder).map_err(io_error(&folder))?;
    for h in humans.humans() {
        let mut trajectory = datasets::Trajectory::default();
        let mut states = String::new();
        for s in &h.states {
            trajectory.push(s.t, s.root());
            states += &serde_json::to_string(s).expect("a state serialises");
            states.push('\n');
        }
        write_atomic(&folder.join(format!("{}.txt", h.id)), |tmp| {
            Ok(trajectory.write_tum(tmp)?)
        })?;
        write_atomic(&folder.join(format!("{}.jsonl", h.id)), |tmp| {
            std::fs::write(tmp, &states).map_err(io_error(tmp))
        })?;
        let cloud = h.cloud_at_state(humans.body(), h.states.len() - 1)?;
        write_cloud(&folder.join(format!("{}.ply", h.id)), &cloud)?;
    }
    Ok(())
}

/// Makes `dir` ready for a new run's results. A missing or empty folder is fine. A folder that
/// holds an earlier run is refused unless `force`, which removes that run's files first, so
/// that no file of the old run can be taken for one of the new. A folder that holds anything
/// else is always refused: it is not ours to clear.
///
/// # Errors
/// [`Error::OutDir`] naming the folder and what to do, or [`Error::Io`].
pub fn prepare_out_dir(dir: &Path, force: bool) -> Result<()> {
    let refuse = |reason: String| Error::OutDir {
        path: dir.to_path_buf(),
        reason,
    };
    if dir.exists() && !dir.is_dir() {
        return Err(refuse("is a file, not a folder".into()));
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    let names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let foreign: Vec<&String> = names.iter().filter(|n| !is_run_entry(n)).collect();
    if !foreign.is_empty() {
        return Err(refuse(format!(
            "holds files that are not a pgslam run ({}); choose an empty or new folder",
            foreign
                .iter()
                .take(3)
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    if names.is_empty() {
        return Ok(());
    }
    if !force {
        return Err(refuse(
            "holds an earlier run; pass --force to replace it, --resume to continue it, or choose another --out".into(),
        ));
    }
    for n in &names {
        let path = dir.join(n);
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|source| Error::Io { path, source })?;
    }
    Ok(())
}

/// Writes `config.toml` into `dir` (created), before the run starts.
///
/// # Errors
/// [`Error::Io`] naming the folder or file.
pub fn write_config(dir: &Path, config: &PipelineConfig) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let path = dir.join("config.toml");
    std::fs::write(&path, config.to_toml()).map_err(io_error(&path))
}

/// Writes the trajectory, the background map and the summary of `run` into `dir`, each
/// through a temporary file and a rename (for runs made without [`crate::RunOptions::results`]).
///
/// # Errors
/// [`Error::Io`] (or a trajectory/PLY error) naming the file.
pub fn write_results(dir: &Path, run: &Run) -> Result<()> {
    write_files(dir, &run.pipeline, &run.summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("pgslam-out-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn an_earlier_run_is_replaced_only_with_force_and_foreign_files_never() {
        let d = scratch("run");
        prepare_out_dir(&d, false).unwrap(); // missing: fine
        std::fs::create_dir_all(d.join("masks")).unwrap();
        prepare_out_dir(&d, false).unwrap_err(); // an (empty) masks folder is a run's
        std::fs::write(d.join("summary.json"), "{}").unwrap();
        let e = prepare_out_dir(&d, false).unwrap_err().to_string();
        assert!(e.contains("earlier run") && e.contains("--force"), "{e}");
        prepare_out_dir(&d, true).unwrap();
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            0,
            "the old run is gone"
        );
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        std::fs::write(d.join("trajectory.txt"), "").unwrap();
        for force in [false, true] {
            let e = prepare_out_dir(&d, force).unwrap_err().to_string();
            assert!(
                e.contains("notes.txt") && e.contains("not a pgslam run"),
                "{e}"
            );
        }
        assert!(
            d.join("notes.txt").is_file(),
            "foreign files are never removed"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
