//! The result files of a run: `trajectory.txt` (TUM), `map.ply` (3DGS layout), `summary.json`
//! and the resolved `config.toml`.

use std::path::Path;

use crate::{Error, PipelineConfig, Result, Run};

/// What a run writes into its folder (files and the `--save-masks` folder).
const RUN_ENTRIES: [&str; 5] = [
    "config.toml",
    "summary.json",
    "trajectory.txt",
    "map.ply",
    "masks",
];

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
    let foreign: Vec<&String> = names
        .iter()
        .filter(|n| !RUN_ENTRIES.contains(&n.as_str()))
        .collect();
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
            "holds an earlier run; pass --force to replace it, or choose another --out".into(),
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
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join("config.toml");
    std::fs::write(&path, config.to_toml()).map_err(|source| Error::Io { path, source })
}

/// Writes the trajectory, the background map and the summary of `run` into `dir`.
///
/// # Errors
/// [`Error::Io`] (or a trajectory/PLY error) naming the file.
pub fn write_results(dir: &Path, run: &Run) -> Result<()> {
    run.pipeline
        .trajectory()
        .write_tum(&dir.join("trajectory.txt"))?;
    splat_core::ply::write_ply(
        &dir.join("map.ply"),
        &run.pipeline.background(),
        splat_core::ply::PlyLayout::Standard,
    )?;
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&run.summary).expect("the summary serialises");
    std::fs::write(&path, json).map_err(|source| Error::Io { path, source })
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
