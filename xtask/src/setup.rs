//! `cargo xtask setup`: what a fresh machine needs beyond cargo — ONNX Runtime (the
//! `libonnxruntime` of the PyPI `onnxruntime` wheel, fetched with pip into the cache where
//! `ort-env` looks) and a check of the committed models.

use std::io::Read;
use std::path::Path;

use anyhow::Context;

/// Arguments of `cargo xtask setup`.
#[derive(clap::Args)]
pub struct SetupArgs {
    /// Python whose pip downloads the onnxruntime wheel.
    #[arg(long, default_value = "python3")]
    python: std::path::PathBuf,
}

/// Runs `cargo xtask setup`.
pub fn run(a: &SetupArgs) -> anyhow::Result<()> {
    let n = crate::models::verify_all()?;
    println!("models: {n} files match SHA256SUMS");
    let lib = ort_env::setup_location().context("no home folder to install ONNX Runtime into")?;
    if lib.is_file() {
        println!("ONNX Runtime: {} (already installed)", lib.display());
        return Ok(());
    }
    let version = ort_env::RUNTIME_VERSION;
    let tmp = std::env::temp_dir().join(format!("pgslam-setup-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let status = std::process::Command::new(&a.python)
        .args([
            "-m",
            "pip",
            "download",
            "--quiet",
            "--no-deps",
            "--only-binary=:all:",
        ])
        .arg(format!("onnxruntime=={version}"))
        .arg("-d")
        .arg(&tmp)
        .status()
        .with_context(|| {
            format!(
                "running {} -m pip: install Python's pip, or set ORT_DYLIB_PATH to a \
                 libonnxruntime {version} yourself",
                a.python.display()
            )
        })?;
    anyhow::ensure!(
        status.success(),
        "pip download onnxruntime=={version} failed ({status})"
    );
    let wheel = std::fs::read_dir(&tmp)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "whl"))
        .context("pip downloaded no wheel")?;
    extract(
        &wheel,
        &format!("onnxruntime/capi/libonnxruntime.so.{version}"),
        &lib,
    )?;
    std::fs::remove_dir_all(&tmp).ok();
    println!(
        "ONNX Runtime: {} (installed from {})",
        lib.display(),
        wheel.display()
    );
    Ok(())
}

/// Copies `member` of the zip `archive` to `to` (via a temporary name, so a broken copy is
/// never taken for an installed runtime).
fn extract(archive: &Path, member: &str, to: &Path) -> anyhow::Result<()> {
    let file =
        std::fs::File::open(archive).with_context(|| format!("opening {}", archive.display()))?;
    let mut zip =
        zip::ZipArchive::new(file).with_context(|| format!("reading {}", archive.display()))?;
    let mut entry = zip
        .by_name(member)
        .with_context(|| format!("{}: no {member}", archive.display()))?;
    let mut bytes = Vec::new();
    entry.read_to_end(&mut bytes)?;
    let dir = to.parent().context("runtime path has no folder")?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let partial = to.with_extension("partial");
    std::fs::write(&partial, bytes).with_context(|| format!("writing {}", partial.display()))?;
    std::fs::rename(&partial, to)?;
    Ok(())
}
