//! ATE on evo's own test trajectories against the figures evo 1.38.1 printed
//! (`../shared/data/README.md`). Needs `PGSLAM_DATA`.

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use eval::{Alignment, Association, AteOptions, Trajectory, ate};

fn data() -> PathBuf {
    PathBuf::from(std::env::var("PGSLAM_DATA").expect("set PGSLAM_DATA to ../shared/data"))
        .join("trajectories/fr2_desk")
}

fn run(alignment: Alignment, max_difference_s: f64) -> eval::Ate {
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
    let r = run(Alignment::Se3, 0.01);
    assert_eq!(r.stats.pairs, 2174);
    assert!((r.stats.rmse - 0.008119).abs() < 1e-6, "{}", r.stats.rmse);
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn unaligned_ate_equals_evo_at_10ms() {
    let r = run(Alignment::None, 0.01);
    assert_eq!(r.stats.pairs, 2174);
    assert!((r.stats.rmse - 3.173994).abs() < 1e-6, "{}", r.stats.rmse);
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn se3_aligned_ate_equals_evo_at_20ms() {
    let r = run(Alignment::Se3, 0.02);
    assert_eq!(r.stats.pairs, 2225);
    assert!((r.stats.rmse - 0.008146).abs() < 1e-6, "{}", r.stats.rmse);
}
