//! `cargo xtask rpe GT EST [--delta D] [--unit frames|metres|seconds] [--component trans|rot]
//! [--all-pairs] [--pairs-from-reference] [--align se3|sim3|none] [--max-diff S] [--json]`

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use datasets::Trajectory;
use eval::{Delta, RpeComponent, RpeOptions, rpe};

use crate::ate::{AlignArg, AssocArg};

#[derive(Clone, Copy, ValueEnum)]
enum UnitArg {
    Frames,
    Metres,
    Seconds,
}

#[derive(Clone, Copy, ValueEnum)]
enum ComponentArg {
    /// Translation error, metres.
    Trans,
    /// Rotation error, degrees.
    Rot,
}

/// Arguments of `cargo xtask rpe`.
#[derive(Args)]
pub struct RpeArgs {
    /// Reference trajectory (TUM format).
    gt: PathBuf,
    /// Estimated trajectory (TUM format).
    est: PathBuf,
    /// Step between the poses of a pair, in `--unit`.
    #[arg(long, default_value_t = 1.0)]
    delta: f64,
    /// Unit of the step (evo: frames or metres; seconds is ours).
    #[arg(long, value_enum, default_value = "frames")]
    unit: UnitArg,
    /// Error component.
    #[arg(long, value_enum, default_value = "trans")]
    component: ComponentArg,
    /// Every start index instead of consecutive pairs.
    #[arg(long)]
    all_pairs: bool,
    /// Choose pairs on the reference (evo chooses them on the estimate).
    #[arg(long)]
    pairs_from_reference: bool,
    /// AlignmentMode before measuring (only sim3 changes RPE).
    #[arg(long, value_enum, default_value = "none")]
    align: AlignArg,
    /// Largest timestamp difference of a pair, seconds.
    #[arg(long, default_value_t = 0.01)]
    max_diff: f64,
    /// Timestamp association.
    #[arg(long, value_enum, default_value = "nearest")]
    assoc: AssocArg,
    /// One JSON object with pairs, rmse, mean, median, std, min, max, sse.
    #[arg(long)]
    json: bool,
}

pub fn run(a: &RpeArgs) -> anyhow::Result<()> {
    let gt = Trajectory::read_tum(&a.gt)?;
    let est = Trajectory::read_tum(&a.est)?;
    let delta = match a.unit {
        UnitArg::Frames => {
            anyhow::ensure!(
                a.delta >= 1.0 && a.delta.fract() == 0.0,
                "--delta in frames must be a whole number ≥ 1"
            );
            Delta::Frames(a.delta as usize)
        }
        UnitArg::Metres => Delta::Metres(a.delta),
        UnitArg::Seconds => Delta::Seconds(a.delta),
    };
    let opts = RpeOptions {
        delta,
        component: match a.component {
            ComponentArg::Trans => RpeComponent::Translation,
            ComponentArg::Rot => RpeComponent::RotationDeg,
        },
        all_pairs: a.all_pairs,
        pairs_from_reference: a.pairs_from_reference,
        alignment: a.align.into(),
        association: a.assoc.into(),
        max_difference_s: a.max_diff,
    };
    let s = rpe(&gt, &est, &opts)
        .with_context(|| format!("RPE of {} against {}", a.est.display(), a.gt.display()))?;
    crate::ate::print_stats(&s, a.json, None);
    Ok(())
}
