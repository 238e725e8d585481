//! `cargo xtask ate GT EST [--align se3|sim3|none] [--max-diff S] [--assoc tum|nearest] [--json]`

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use datasets::Trajectory;
use eval::{AlignmentMode, Association, AteOptions, ate};

#[derive(Clone, Copy, ValueEnum)]
pub enum AlignArg {
    Se3,
    Sim3,
    None,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum AssocArg {
    /// One-to-one greedy within max-diff (TUM associate.py / evaluate_ate.py).
    Tum,
    /// Nearest timestamp from the shorter trajectory (evo).
    Nearest,
}

impl From<AlignArg> for AlignmentMode {
    fn from(a: AlignArg) -> Self {
        match a {
            AlignArg::Se3 => AlignmentMode::Se3,
            AlignArg::Sim3 => AlignmentMode::Sim3,
            AlignArg::None => AlignmentMode::None,
        }
    }
}

impl From<AssocArg> for Association {
    fn from(a: AssocArg) -> Self {
        match a {
            AssocArg::Tum => Association::Tum,
            AssocArg::Nearest => Association::Nearest,
        }
    }
}

/// Arguments of `cargo xtask ate`.
#[derive(Args)]
pub struct AteArgs {
    /// Reference trajectory (TUM format).
    gt: PathBuf,
    /// Estimated trajectory (TUM format).
    est: PathBuf,
    /// AlignmentMode of the estimate onto the reference.
    #[arg(long, value_enum, default_value = "se3")]
    align: AlignArg,
    /// Largest timestamp difference of a pair, seconds (evo's default; TUM uses 0.02).
    #[arg(long, default_value_t = 0.01)]
    max_diff: f64,
    /// Seconds added to the estimate's timestamps.
    #[arg(long, default_value_t = 0.0)]
    offset: f64,
    /// Timestamp association.
    #[arg(long, value_enum, default_value = "nearest")]
    assoc: AssocArg,
    /// One JSON object with pairs, rmse, mean, median, std, min, max, sse (metres).
    #[arg(long)]
    json: bool,
}

pub fn run(a: &AteArgs) -> anyhow::Result<()> {
    let gt = Trajectory::read_tum(&a.gt)?;
    let est = Trajectory::read_tum(&a.est)?;
    let opts = AteOptions {
        alignment: a.align.into(),
        association: a.assoc.into(),
        max_difference_s: a.max_diff,
        offset_s: a.offset,
    };
    let r = ate(&gt, &est, &opts)
        .with_context(|| format!("ATE of {} against {}", a.est.display(), a.gt.display()))?;
    let scale = matches!(a.align, AlignArg::Sim3).then_some(r.alignment.scale);
    print_stats(&r.stats, a.json, scale);
    Ok(())
}

/// Prints error statistics as text lines or one JSON object; `scale` of a Sim(3) alignment.
pub fn print_stats(s: &eval::ErrorStats, json: bool, scale: Option<f64>) {
    if json {
        let mut v = serde_json::json!({
            "pairs": s.pairs, "rmse": s.rmse, "mean": s.mean, "median": s.median,
            "std": s.std, "min": s.min, "max": s.max, "sse": s.sse,
        });
        if let Some(sc) = scale {
            v["scale"] = sc.into();
        }
        println!("{v}");
        return;
    }
    println!("pairs   {}", s.pairs);
    for (k, v) in [
        ("rmse", s.rmse),
        ("mean", s.mean),
        ("median", s.median),
        ("std", s.std),
        ("min", s.min),
        ("max", s.max),
        ("sse", s.sse),
    ] {
        println!("{k:<7} {v:.6}");
    }
    if let Some(sc) = scale {
        println!("scale   {sc:.6}");
    }
}
