//! Errors of the flow crate.

use std::path::PathBuf;

/// A flow error; file errors name the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// A file's content is not what its format requires.
    #[error("{path}: {message}")]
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
    /// An ONNX model failed to load or run, or broke the documented contract.
    #[error("model: {0}")]
    Model(String),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, Error>;
