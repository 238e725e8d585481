//! The crate's error type.

use std::path::PathBuf;

/// Errors of the evaluation crate; each names the file (and line) or the quantity at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A malformed line in a text file.
    #[error("{}:{line}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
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
    /// Inputs for which a metric is not defined (too few pairs, collinear positions…).
    #[error("{0}")]
    Degenerate(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
