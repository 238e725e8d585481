//! The crate's error type: every failure names the file or input concerned.

use std::path::PathBuf;

/// A perception error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The ONNX runtime or a model failed to load or run (the message names the file).
    #[error(transparent)]
    Model(#[from] ort_env::Error),
    /// A model ran but its output broke the documented contract.
    #[error("{}: {reason}", path.display())]
    Contract {
        /// The model.
        path: PathBuf,
        /// What was wrong with its output.
        reason: String,
    },
    /// A file or folder could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("{}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
    /// A file's content is not what its format requires.
    #[error("{}: {reason}", path.display())]
    File {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// Inputs that do not fit together (sizes, intrinsics, options).
    #[error("invalid input: {0}")]
    Input(String),
    /// An error from splat-core's types.
    #[error(transparent)]
    Core(#[from] splat_core::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn io_error(path: &std::path::Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(crate) fn file_error(path: &std::path::Path, reason: impl std::fmt::Display) -> Error {
    Error::File {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}
