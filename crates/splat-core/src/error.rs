//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in splat-core; bad user data is an `Err`, bugs are panics.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Camera intrinsics that cannot describe a pinhole camera.
    #[error("invalid intrinsics: {reason}")]
    InvalidIntrinsics {
        /// What is wrong.
        reason: String,
    },
    /// A pose with NaN/Inf entries or a zero-length rotation quaternion.
    #[error("invalid pose: {reason}")]
    InvalidPose {
        /// What is wrong.
        reason: String,
    },
    /// Two things that must have the same size do not.
    #[error("size mismatch in {what}: expected {expected}, got {got}")]
    SizeMismatch {
        /// Which buffer or image.
        what: String,
        /// The size it must have.
        expected: String,
        /// The size it has.
        got: String,
    },
    /// A render option outside its domain.
    #[error("invalid render option: {reason}")]
    InvalidOption {
        /// What is wrong.
        reason: String,
    },
    /// A feature the renderer does not implement for this input.
    #[error("unsupported: {reason}")]
    Unsupported {
        /// What is not supported.
        reason: String,
    },
    /// A rendering backend (a GPU device) failed.
    #[error("{backend} backend: {reason}")]
    Backend {
        /// Which backend.
        backend: &'static str,
        /// What failed.
        reason: String,
    },
    /// A PLY file that cannot be read as a 3DGS splat file.
    #[error("{}: invalid PLY: {reason}", path.display())]
    InvalidPly {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the header line or element where known.
        reason: String,
    },
    /// An I/O failure on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
