//! `cargo xtask synth ARGS…`: writes a synthetic dynamic RGB-D sequence with full ground truth,
//! by `pgslam synth ARGS…` (the generator needs the body model and flow crates, which xtask
//! does not build); `pgslam synth --help` lists the options.

/// Arguments of `cargo xtask synth`, passed on unchanged.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// `--preset P --out DIR [--frames N] [--seed S] [--width W --height H]`, as `pgslam synth`.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    args: Vec<String>,
}

/// Runs `cargo xtask synth` through `pgslam synth`.
pub fn run(a: &SynthArgs) -> anyhow::Result<()> {
    crate::pgslam_bin::run(std::iter::once("synth".to_string()).chain(a.args.iter().cloned()))
}
