//! `cargo xtask ate GT EST [--align se3|sim3|none] [--max-diff S] [--assoc tum|nearest] [--json]
//! [--camera GT_CAMERA EST_CAMERA]`

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use datasets::Trajectory;
use eval::{AlignmentMode, Association, AteOptions, ate, pose_alignment};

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
    /// Align EST with the SE(3) alignment of these camera trajectories (reference, estimate)
    /// instead of its own, then score it without another alignment. For a trajectory estimated
    /// in the camera's world, such as a human's root (`humans/<id>.txt` against
    /// `trajectory.txt`): its error then includes the camera's. The cameras are aligned on
    /// their poses (positions and orientations, `eval::pose_alignment`): a position-only fit
    /// is loose in rotation on a short or straight camera path, which metres away moves the
    /// human by centimetres.
    #[arg(long, num_args = 2, value_names = ["GT_CAMERA", "EST_CAMERA"])]
    camera: Option<Vec<PathBuf>>,
}

pub fn run(a: &AteArgs) -> anyhow::Result<()> {
    let gt = Trajectory::read_tum(&a.gt)?;
    let mut est = Trajectory::read_tum(&a.est)?;
    let mut opts = AteOptions {
        alignment: a.align.into(),
        association: a.assoc.into(),
        max_difference_s: a.max_diff,
        offset_s: a.offset,
    };
    if let Some([gt_camera, est_camera]) = a.camera.as_deref() {
        if !matches!(a.align, AlignArg::Se3) {
            bail!("--camera aligns the cameras in SE(3) only: leave --align at se3");
        }
        let context = || {
            format!(
                "aligning the cameras {} and {}",
                est_camera.display(),
                gt_camera.display()
            )
        };
        let (gt_cam, est_cam) = (
            Trajectory::read_tum(gt_camera)?,
            Trajectory::read_tum(est_camera)?,
        );
        in_aligned_camera_world(&mut est, &gt_cam, &est_cam, &opts).with_context(context)?;
        opts.alignment = AlignmentMode::None;
    }
    let r = ate(&gt, &est, &opts)
        .with_context(|| format!("ATE of {} against {}", a.est.display(), a.gt.display()))?;
    let scale = matches!(a.align, AlignArg::Sim3).then_some(r.alignment.scale);
    print_stats(&r.stats, a.json, scale);
    Ok(())
}

/// Moves `est`'s positions by the SE(3) pose alignment of `est_camera` onto `gt_camera`
/// (the ATE scores positions only, so only they are moved).
fn in_aligned_camera_world(
    est: &mut Trajectory,
    gt_camera: &Trajectory,
    est_camera: &Trajectory,
    opts: &AteOptions,
) -> eval::Result<()> {
    let camera = pose_alignment(gt_camera, est_camera, opts)?;
    for p in &mut est.poses {
        p.translation = camera.apply(p.translation);
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};
    use splat_core::Pose;

    fn trajectory(points: impl Iterator<Item = (f64, Pose)>) -> Trajectory {
        let mut t = Trajectory::default();
        points.for_each(|(s, p)| t.push(s, p));
        t
    }

    #[test]
    fn a_trajectory_in_the_camera_world_is_scored_after_the_cameras_alignment() {
        // The estimate's world is the reference world moved by `w`; the human estimate is
        // off by 1 cm along x at every frame, which its own alignment would absorb.
        let w = Pose {
            rotation: DQuat::from_rotation_y(0.5) * DQuat::from_rotation_x(0.2),
            translation: DVec3::new(0.3, -1.0, 2.0),
        };
        let frames = 0..40;
        let camera = |i: usize| Pose {
            rotation: DQuat::from_rotation_z(0.02 * i as f64),
            translation: DVec3::new(0.01 * i as f64, 0.002 * (i * i) as f64 * 0.1, 0.0),
        };
        let human = |i: usize| Pose {
            rotation: DQuat::IDENTITY,
            translation: DVec3::new(
                -1.0 + 0.05 * i as f64,
                0.1 * (0.3 * i as f64).sin(),
                3.0 + 0.002 * (i * i) as f64,
            ),
        };
        let t = |i: usize| i as f64 / 30.0;
        let gt_camera = trajectory(frames.clone().map(|i| (t(i), camera(i))));
        let est_camera = trajectory(frames.clone().map(|i| (t(i), w.inverse() * camera(i))));
        let gt_human = trajectory(frames.clone().map(|i| (t(i), human(i))));
        let shifted = |i: usize| Pose {
            translation: human(i).translation + DVec3::X * 0.01,
            ..human(i)
        };
        let mut est_human = trajectory(frames.map(|i| (t(i), w.inverse() * shifted(i))));
        let opts = AteOptions {
            alignment: AlignmentMode::Se3,
            association: Association::Nearest,
            max_difference_s: 0.01,
            offset_s: 0.0,
        };
        let own = ate(&gt_human, &est_human, &opts).unwrap().stats.rmse;
        assert!(own < 1e-6, "its own alignment absorbs the offset: {own}");
        in_aligned_camera_world(&mut est_human, &gt_camera, &est_camera, &opts).unwrap();
        let none = AteOptions {
            alignment: AlignmentMode::None,
            ..opts
        };
        let rmse = ate(&gt_human, &est_human, &none).unwrap().stats.rmse;
        assert!((rmse - 0.01).abs() < 1e-6, "{rmse}");
    }
}
