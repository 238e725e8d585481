//! The crate's error type.

/// Errors of the metrics; each names the quantity at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Inputs for which a metric is not defined (too few pairs, collinear positions…).
    #[error("{0}")]
    Degenerate(String),
    /// Images (or a mask) of different sizes.
    #[error(transparent)]
    Image(#[from] splat_core::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
