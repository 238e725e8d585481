//! pgslam's ONNX Runtime glue, shared by the crates that run networks (`flow`'s RAFT, `smpl`'s
//! regressor, `perception`): ONNX Runtime is loaded at run time from a library the user
//! supplies (`ORT_DYLIB_PATH`, an absolute path, e.g. the `libonnxruntime.so.1.31.1` of the
//! `onnxruntime` PyPI wheel), the process keeps the one environment the runtime allows, and
//! every model is checked against its documented input and output names when it is loaded.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub use ort;
use ort::environment::Environment;
use ort::session::Session;

/// The environment variable naming the ONNX Runtime library.
pub const ORT_DYLIB_ENV: &str = "ORT_DYLIB_PATH";

/// A runtime or model error; the message names the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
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

/// The process's one ONNX Runtime environment, created from the first runtime library asked
/// for; asking for another library later is an error rather than a silent switch.
///
/// # Errors
/// A missing or unloadable library (too old for `ort`'s API level, not a runtime), or a
/// different library than the one already loaded.
pub fn environment(runtime: &Path) -> Result<Environment, Error> {
    static ENV: Mutex<Option<(PathBuf, Environment)>> = Mutex::new(None);
    let mut env = ENV
        .lock()
        .map_err(|_| Error::new(runtime, "runtime initialisation panicked earlier"))?;
    if let Some((loaded, e)) = env.as_ref() {
        if loaded != runtime {
            return Err(Error::new(
                runtime,
                format!("ONNX Runtime is already loaded from {}", loaded.display()),
            ));
        }
        return Ok(e.clone());
    }
    if !runtime.is_file() {
        return Err(Error::new(runtime, "ONNX Runtime library not found"));
    }
    let e = ort::init_from(runtime)
        .map_err(|e| Error::new(runtime, e))?
        .build()
        .map_err(|e| Error::new(runtime, e))?;
    *env = Some((runtime.to_path_buf(), e.clone()));
    Ok(e)
}

/// Loads `model` and checks that its inputs are exactly `inputs` (in order) and that it has
/// every output in `outputs`.
///
/// # Errors
/// A missing or invalid model, a runtime error, or a model off the contract — naming the file.
pub fn load_session(
    model: &Path,
    runtime: &Path,
    inputs: &[&str],
    outputs: &[&str],
) -> Result<Session, Error> {
    if !model.is_file() {
        return Err(Error::new(model, "model file not found"));
    }
    let env = environment(runtime)?;
    let session = Session::builder(&env)
        .and_then(|mut b| b.commit_from_file(model))
        .map_err(|e| Error::new(model, e))?;
    let names = |o: &[ort::value::Outlet]| -> Vec<String> {
        o.iter().map(|x| x.name().to_string()).collect()
    };
    let (have_in, have_out) = (names(session.inputs()), names(session.outputs()));
    if have_in != inputs || !outputs.iter().all(|o| have_out.iter().any(|h| h == o)) {
        return Err(Error::new(
            model,
            format!(
                "inputs {have_in:?} and outputs {have_out:?} do not follow the contract \
                 (inputs {inputs:?}, outputs including {outputs:?})"
            ),
        ));
    }
    Ok(session)
}
