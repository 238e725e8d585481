//! Errors of the smpl crate.

use std::path::PathBuf;

/// An smpl error; file errors name the file (and the array, for model files).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is not what its format requires.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An invalid argument (a pose of the wrong length, a non-finite value, …).
    #[error("invalid input: {0}")]
    Invalid(String),
    /// A fit that could not be carried out.
    #[error("fit: {0}")]
    Fit(String),
    /// ONNX Runtime or a regressor model could not be loaded.
    #[cfg(feature = "onnx")]
    #[error(transparent)]
    Runtime(#[from] ort_env::Error),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, Error>;
