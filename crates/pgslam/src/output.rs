//! The result files of a run: `trajectory.txt` (TUM), `map.ply` (3DGS layout), `summary.json`
//! and the resolved `config.toml`.

use std::path::Path;

use crate::{Error, PipelineConfig, Result, Run};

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
