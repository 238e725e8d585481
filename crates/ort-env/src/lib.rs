//! pgslam's ONNX Runtime glue, shared by the crates that run networks (`flow`'s RAFT, `smpl`'s
//! regressor, `perception`): ONNX Runtime is loaded at run time from a library the user
//! supplies (`ORT_DYLIB_PATH`, an absolute path, e.g. the `libonnxruntime.so.1.31.1` of the
//! `onnxruntime` PyPI wheel), the process keeps the one environment the runtime allows, and
//! every model is checked against its documented input and output names when it is loaded.

//!
//! Without its default feature `runtime` the crate only locates the runtime
//! ([`setup_location`], [`runtime_from_env`]) and does not build `ort`: that is all
//! `cargo xtask setup` needs.

use std::path::{Path, PathBuf};

#[cfg(feature = "runtime")]
mod session;

#[cfg(feature = "runtime")]
pub use ort;
#[cfg(feature = "runtime")]
pub use session::{environment, load_session};

/// The environment variable naming the ONNX Runtime library.
pub const ORT_DYLIB_ENV: &str = "ORT_DYLIB_PATH";

/// A runtime or model error; the message names the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct Error {
    /// The library or model concerned.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

impl Error {
    /// An error about `path`.
    pub fn new(path: &Path, message: impl std::fmt::Display) -> Self {
        Self {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }
}

/// The ONNX Runtime version pgslam is built and tested against.
pub const RUNTIME_VERSION: &str = "1.31.1";

/// Where `cargo xtask setup` installs the runtime: `$XDG_CACHE_HOME/pgslam/` or
/// `~/.cache/pgslam/`, then `onnxruntime-<version>/libonnxruntime.so.<version>`; `None`
/// without a home folder.
pub fn setup_location() -> Option<PathBuf> {
    // An empty variable counts as unset (the XDG rule), so it never yields a relative path.
    let set = |v: &str| std::env::var_os(v).filter(|s| !s.is_empty());
    let cache = set("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| set("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(
        cache
            .join("pgslam")
            .join(format!("onnxruntime-{RUNTIME_VERSION}"))
            .join(format!("libonnxruntime.so.{RUNTIME_VERSION}")),
    )
}

/// The runtime library: the one `ORT_DYLIB_PATH` names, else the one `cargo xtask setup`
/// installed ([`setup_location`]).
///
/// # Errors
/// When the variable is unset and setup has not installed one.
pub fn runtime_from_env() -> Result<PathBuf, Error> {
    if let Some(p) = std::env::var_os(ORT_DYLIB_ENV) {
        return Ok(PathBuf::from(p));
    }
    match setup_location() {
        Some(p) if p.is_file() => Ok(p),
        other => Err(Error::new(
            Path::new(ORT_DYLIB_ENV),
            format!(
                "is not set and no runtime is installed at {}: run `cargo xtask setup`, or \
                 point {ORT_DYLIB_ENV} at libonnxruntime {RUNTIME_VERSION} (absolute path)",
                other.map_or_else(|| "~/.cache/pgslam".into(), |p| p.display().to_string())
            ),
        )),
    }
}
