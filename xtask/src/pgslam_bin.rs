//! The release `pgslam` binary as a subprocess (the xtask pattern): commands that run the
//! pipeline or the scene generator build it on first use, so xtask itself stays light.

use std::ffi::OsStr;
use std::process::Command;

use anyhow::Context;

/// Runs `pgslam ARGS…` through `cargo run --release -p pgslam-cli`.
pub fn run<I, S>(args: I) -> anyhow::Result<()>
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let args: Vec<_> = args.into_iter().map(|a| a.as_ref().to_owned()).collect();
    let status = Command::new(&cargo)
        .args(["run", "--release", "--quiet", "-p", "pgslam-cli", "--"])
        .args(&args)
        .status()
        .with_context(|| format!("running {} run -p pgslam-cli", cargo.to_string_lossy()))?;
    anyhow::ensure!(
        status.success(),
        "pgslam {} failed ({status})",
        args.iter()
            .map(|a| a.to_string_lossy())
            .collect::<Vec<_>>()
            .join(" ")
    );
    Ok(())
}
