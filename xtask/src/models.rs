//! `cargo xtask models`: checks the committed ONNX files (`models/mediapipe/`,
//! `models/human-models/`) against their `SHA256SUMS`, or (`--convert`) reruns the MediaPipe
//! conversion from the mediapipe wheel (`models/mediapipe/convert.py`, which verifies against
//! TFLite and rewrites the checksums). MoveNet's conversion needs the npm package and is run by
//! hand (`models/human-models/README.md`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use sha2::{Digest, Sha256};

/// Arguments of `cargo xtask models`.
#[derive(clap::Args)]
pub struct ModelsArgs {
    /// Rerun the conversion instead of checking (needs models/mediapipe/requirements.txt).
    #[arg(long)]
    convert: bool,
    /// Python with the conversion's requirements (for --convert).
    #[arg(long, default_value = "python3")]
    python: PathBuf,
    /// The mediapipe 0.10.14 wheel (for --convert; else it is downloaded with pip).
    #[arg(long)]
    wheel: Option<PathBuf>,
}

/// The committed MediaPipe models folder.
fn mediapipe_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/mediapipe")
}

/// Every committed models folder with a `SHA256SUMS`.
fn dirs() -> [PathBuf; 2] {
    [
        mediapipe_dir(),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/human-models"),
    ]
}

/// Checks every committed model against its folder's `SHA256SUMS`; returns how many.
pub fn verify_all() -> anyhow::Result<usize> {
    dirs().iter().map(|d| verify(d)).sum()
}

/// Checks every file listed in `dir/SHA256SUMS`; returns how many.
fn verify(dir: &Path) -> anyhow::Result<usize> {
    let sums = dir.join("SHA256SUMS");
    let text =
        std::fs::read_to_string(&sums).with_context(|| format!("reading {}", sums.display()))?;
    let mut n = 0;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let (want, name) = line
            .split_once("  ")
            .with_context(|| format!("{}: malformed line '{line}'", sums.display()))?;
        let path = dir.join(name.trim());
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let got = format!("{:x}", Sha256::digest(&bytes));
        anyhow::ensure!(
            got == want,
            "{}: SHA-256 {got}, SHA256SUMS says {want} (a partial checkout or a Git LFS pointer?)",
            path.display()
        );
        n += 1;
    }
    Ok(n)
}

/// Runs `cargo xtask models`.
pub fn run(a: &ModelsArgs) -> anyhow::Result<()> {
    if a.convert {
        let dir = mediapipe_dir();
        let mut cmd = std::process::Command::new(&a.python);
        cmd.arg(dir.join("convert.py")).arg("--out").arg(&dir);
        if let Some(w) = &a.wheel {
            cmd.arg("--wheel").arg(w);
        }
        let status = cmd.status().with_context(|| {
            format!(
                "running {} (see models/mediapipe/README.md)",
                a.python.display()
            )
        })?;
        anyhow::ensure!(status.success(), "convert.py failed ({status})");
    }
    let n = verify_all()?;
    println!("{n} models in models/mediapipe and models/human-models match SHA256SUMS");
    Ok(())
}
