//! Checkpoints: everything a run needs to go on where it stopped (`pgslam run --resume`).
//!
//! `OUT/checkpoint.bin` is `MAGIC`, a format version, a 64-bit FNV-1a hash of the payload and
//! the payload: the run's selection and tallies and the pipeline's state (local maps with
//! their optimiser moments and keyframes, the tracker's pose and velocity, the instance
//! tracks, the last masks, the trajectory) in bincode, whose floats round-trip bit for bit.
//! The network sessions and the rasterizer hold no state and are opened again. Nothing in the
//! pipeline draws random numbers, so there is no generator to save.

use std::path::{Path, PathBuf};

use crate::{Error, PipelineConfig, Result};

const MAGIC: &[u8; 8] = b"PGSLAMCK";
/// Bumped whenever the saved state changes shape.
const VERSION: u32 = 4;

/// The file name of a run folder's checkpoint.
pub(crate) const FILE: &str = "checkpoint.bin";

/// A saved run, between two frames.
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct Checkpoint {
    /// The source's name.
    pub sequence: String,
    /// The configuration the run was made with (a resumed run must use the same).
    pub config: PipelineConfig,
    /// The run's frame selection: stride, cap, and the selected frames handled so far.
    pub stride: usize,
    pub max_frames: Option<usize>,
    pub handled: usize,
    /// The run loop's totals.
    pub tally: crate::run::Tally,
    /// The pipeline's state.
    pub pipeline: crate::pipeline::PipelineState,
    /// … and its time per stage.
    pub times: crate::StageTimes,
    /// Classes of the instances written by `--save-masks`, if it was on.
    pub mask_classes: Option<std::collections::BTreeMap<u16, perception::Class>>,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn corrupt(path: &Path, reason: impl Into<String>) -> Error {
    Error::Checkpoint {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl Checkpoint {
    /// Writes `dir/checkpoint.bin` through a temporary file and a rename.
    pub(crate) fn save(&self, dir: &Path) -> Result<()> {
        let path = dir.join(FILE);
        let payload = bincode::serialize(self).map_err(|e| corrupt(&path, e.to_string()))?;
        let mut bytes = Vec::with_capacity(payload.len() + 20);
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&fnv1a(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        crate::output::write_atomic(&path, |tmp| {
            std::fs::write(tmp, &bytes).map_err(|source| Error::Io {
                path: tmp.to_path_buf(),
                source,
            })
        })
    }

    /// Reads `dir/checkpoint.bin`.
    ///
    /// # Errors
    /// [`Error::Checkpoint`] when there is none, or it is of another version or corrupt.
    pub(crate) fn load(dir: &Path) -> Result<Self> {
        let path: PathBuf = dir.join(FILE);
        let bytes = std::fs::read(&path).map_err(|e| {
            corrupt(
                &path,
                format!("cannot be read ({e}); the run wrote no checkpoint to resume from"),
            )
        })?;
        if bytes.len() < 20 || &bytes[..8] != MAGIC {
            return Err(corrupt(&path, "is not a pgslam checkpoint"));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(corrupt(
                &path,
                format!("has format version {version}, this pgslam reads {VERSION}"),
            ));
        }
        let hash = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
        let payload = &bytes[20..];
        if fnv1a(payload) != hash {
            return Err(corrupt(&path, "is corrupt (its checksum does not match)"));
        }
        bincode::deserialize(payload).map_err(|e| corrupt(&path, e.to_string()))
    }
}
