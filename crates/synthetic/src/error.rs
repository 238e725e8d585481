//! The crate's error type.

use std::path::PathBuf;

/// Errors of the generator; file errors name the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// An image could not be encoded or written.
    #[error("{}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
    /// A configuration the generator cannot honour.
    #[error("invalid synthetic configuration: {0}")]
    Invalid(String),
    /// The body model failed to pose a human.
    #[error("body model: {0}")]
    Body(#[from] smpl::Error),
    /// A flow field could not be built or written.
    #[error(transparent)]
    Flow(#[from] flow::Error),
    /// A trajectory could not be written.
    #[error(transparent)]
    Dataset(#[from] datasets::Error),
    /// Rendering the demo scene failed.
    #[error(transparent)]
    Render(#[from] splat_core::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
