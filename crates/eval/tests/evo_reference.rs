//! ATE on evo's own test trajectories against the figures evo 1.38.1 printed
//! (`../shared/data/README.md`). Needs `PGSLAM_DATA`.

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use eval::{AlignmentMode, Association, AteOptions, Trajectory, ate};

fn data() -> PathBuf {
    PathBuf::from(std::env::var("PGSLAM_DATA").expect("set PGSLAM_DATA to ../shared/data"))
        .join("trajectories/fr2_desk")
}

fn run(alignment: AlignmentMode, max_difference_s: f64) -> eval::Ate {
    let gt = Trajectory::read_tum(&data().join("fr2_desk_groundtruth.txt")).unwrap();
    let est = Trajectory::read_tum(&data().join("fr2_desk_ORB.txt")).unwrap();
    let opts = AteOptions {
        alignment,
        association: Association::Nearest,
        max_difference_s,
        offset_s: 0.0,
    };
    ate(&gt, &est, &opts).unwrap()
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn se3_aligned_ate_equals_evo_at_10ms() {
    let r = run(AlignmentMode::Se3, 0.01);
    assert_eq!(r.stats.pairs, 2174);
    assert!((r.stats.rmse - 0.008119).abs() < 1e-6, "{}", r.stats.rmse);
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn unaligned_ate_equals_evo_at_10ms() {
    let r = run(AlignmentMode::None, 0.01);
    assert_eq!(r.stats.pairs, 2174);
    assert!((r.stats.rmse - 3.173994).abs() < 1e-6, "{}", r.stats.rmse);
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn se3_aligned_ate_equals_evo_at_20ms() {
    let r = run(AlignmentMode::Se3, 0.02);
    assert_eq!(r.stats.pairs, 2225);
    assert!((r.stats.rmse - 0.008146).abs() < 1e-6, "{}", r.stats.rmse);
}

/// RPE against evo 1.38.1's `metrics.RPE` on the same files after
/// `sync.associate_trajectories(max_diff=0.01)`, consecutive pairs (measured with evo's Python
/// API on this machine; `evo_rpe tum GT EST --delta D --delta_unit U` prints the same rmse).
fn rpe_case(delta: eval::Delta, component: eval::RpeComponent) -> eval::ErrorStats {
    let gt = Trajectory::read_tum(&data().join("fr2_desk_groundtruth.txt")).unwrap();
    let est = Trajectory::read_tum(&data().join("fr2_desk_ORB.txt")).unwrap();
    let opts = eval::RpeOptions {
        delta,
        component,
        ..eval::RpeOptions::default()
    };
    eval::rpe(&gt, &est, &opts).unwrap()
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn rpe_equals_evo() {
    use eval::{Delta, RpeComponent};
    let cases = [
        (
            Delta::Frames(1),
            RpeComponent::Translation,
            2173,
            0.003490321,
            0.019484679,
        ),
        (
            Delta::Frames(10),
            RpeComponent::RotationDeg,
            217,
            0.420644708,
            1.47995638,
        ),
        (
            Delta::Metres(0.5),
            RpeComponent::Translation,
            36,
            0.009616656,
            0.018428929,
        ),
    ];
    for (delta, component, pairs, rmse, max) in cases {
        let s = rpe_case(delta, component);
        assert_eq!(s.pairs, pairs, "{delta:?}");
        assert!(
            (s.rmse - rmse).abs() < 1e-6,
            "{delta:?}: rmse {} vs evo {rmse}",
            s.rmse
        );
        assert!(
            (s.max - max).abs() < 1e-6,
            "{delta:?}: max {} vs evo {max}",
            s.max
        );
    }
}
