//! Errors of the flow crate.

use std::path::PathBuf;

/// A flow error; file errors name the file.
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
    /// Inputs that must agree in size do not.
    #[error("size mismatch: {0}")]
    Size(String),
    /// An invalid option or input value.
    #[error("invalid input: {0}")]
    Invalid(String),
    /// An ONNX model failed to run, or broke the documented contract.
    #[error("model: {0}")]
    Model(String),
    /// ONNX Runtime or a model could not be loaded.
    #[cfg(feature = "onnx")]
    #[error(transparent)]
    Runtime(#[from] ort_env::Error),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, Error>;
