//! The facade's error type: what a run can fail on, each naming its source.

use std::path::PathBuf;

/// Errors of a pipeline run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A checkpoint cannot be read, or does not belong to the run being resumed.
    #[error("checkpoint {}: {reason}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: std::path::PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Rendering failed (invalid intrinsics, a backend error).
    #[error(transparent)]
    Render(#[from] splat_core::Error),
    /// A frame could not be loaded from its source.
    // The message carries the whole cause, so it is not also chained as a `source`.
    #[error("frame {index} of {source_name}: {error}")]
    Frame {
        /// The source's name.
        source_name: String,
        /// Frame index in the source.
        index: usize,
        /// What the source reported.
        error: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The optical flow of the flow constraint failed.
    #[error(transparent)]
    Flow(#[from] flow::Error),
    /// A dynamic-mask source failed.
    #[error(transparent)]
    Perception(#[from] perception::Error),
    /// A foreground map (a rigid item's or a human's) failed.
    #[error(transparent)]
    Foreground(#[from] mapping_fg::Error),
    /// A metric could not be computed (no timestamps pair with the ground truth, …).
    #[error(transparent)]
    Metric(#[from] eval::Error),
    /// A trajectory could not be written.
    #[error(transparent)]
    Dataset(#[from] datasets::Error),
    /// A configuration file could not be read or has unknown keys or bad values.
    #[error("{}: {reason}", path.display())]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A result file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The person detector is enabled but cannot be loaded (no ONNX Runtime, a missing or
    /// broken model file).
    #[error(
        "the person detector ([perception] network = true, the default) cannot be loaded: \
         {source}. Run `cargo xtask setup` (or set ORT_DYLIB_PATH / PGSLAM_MODELS), or run \
         without it: `network = false` under [perception] in a --config file (without \
         CenterNet alone: `centernet = false` under [perception.persons])"
    )]
    Detector {
        /// Why it did not load.
        source: perception::Error,
    },
    /// A configuration value out of its range (the message names key, value and range).
    #[error("configuration: {0}")]
    ConfigValue(String),
    /// The output folder cannot take a new run's results.
    #[error("output folder {}: {reason}", path.display())]
    OutDir {
        /// The folder.
        path: PathBuf,
        /// Why, and what to do.
        reason: String,
    },
    /// A request outside what a saved run holds (a time outside its frames).
    #[error("{0}")]
    NotInRun(String),
    /// Run options that select nothing to do.
    #[error("invalid run options: {0}")]
    Invalid(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
