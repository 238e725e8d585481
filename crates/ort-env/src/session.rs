//! The one runtime environment of the process, and model sessions checked against their
//! contracts.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::environment::Environment;
use ort::session::Session;

use crate::Error;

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
/// The session's worker threads sleep when a run has no work for them rather than spin (ONNX
/// Runtime's default). pgslam runs its networks between rayon stages on the same cores, and
/// spinning workers took those cores from the stages after them: on the Bonn `crowd` slice
/// (2 cores) tracking took 86 ms a frame against 58 with the workers asleep, and the whole
/// pipeline ran at 3.5 fps against 4.6, with identical results (`docs/tuning.md`).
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
        .and_then(|b| b.with_intra_op_spinning(false).map_err(Into::into))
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
