//! `cargo xtask …`: project tasks, one small module per command.

#[cfg(test)]
mod architecture_tests;
mod ate;
mod download;
mod eval;
mod items;
mod models;
mod pgslam_bin;
mod rpe;
mod setup;
mod synth;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "cargo xtask", about = "pgslam project tasks")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Absolute trajectory error of EST against GT (TUM files), as evo_ape / evaluate_ate.py.
    Ate(ate::AteArgs),
    /// Error of every rigid item a run found against the reference items (synthetic
    /// `objects.txt`), after the camera trajectory's alignment.
    Items(items::ItemsArgs),
    /// Score trajectories per sequence and write a Table-I-shaped report.
    Eval(eval::EvalArgs),
    /// Download and extract benchmark sequences (TUM, Bonn, NeuMan).
    Download(download::DownloadArgs),
    /// Check the committed MediaPipe ONNX models (or rerun their conversion with --convert).
    Models(models::ModelsArgs),
    /// Prepare a fresh machine: ONNX Runtime into the cache, models checked.
    Setup(setup::SetupArgs),
    /// Relative pose error of EST against GT (TUM files), as evo_rpe.
    Rpe(rpe::RpeArgs),
    /// Write a synthetic dynamic RGB-D sequence with full ground truth (camera, items, humans,
    /// masks, flow).
    Synth(synth::SynthArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Ate(args) => ate::run(&args),
        Command::Rpe(args) => rpe::run(&args),
        Command::Download(args) => download::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Items(args) => items::run(&args),
        Command::Synth(args) => synth::run(&args),
        Command::Models(args) => models::run(&args),
        Command::Setup(args) => setup::run(&args),
    }
}
