//! The motion ΔM of a rigid item between two frames from 3-D–3-D matches (§IV-B2): the SVD
//! (Horn/Umeyama) fit inside RANSAC, since flow is wrong at mask edges and occlusions.

use eval::{AlignmentMode, umeyama};
use glam::{DQuat, DVec3};
use splat_core::Pose;

use crate::{Error, Result};

/// RANSAC options (TOML `[items.map.ransac]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RansacConfig {
    /// Hypotheses drawn (3 matches each).
    pub iterations: usize,
    /// A match is an inlier when the motion maps its first point within this distance of its
    /// second (m). Twice the Kinect depth noise at 2 m.
    pub inlier_m: f64,
    /// Seed of the sample draws: runs are deterministic.
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            iterations: 100,
            inlier_m: 0.02,
            seed: 0x5EED,
        }
    }
}

/// A fitted motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionEstimate {
    /// ΔM: `after ≈ delta · before`.
    pub delta: Pose,
    /// Matches within [`RansacConfig::inlier_m`] of the final fit.
    pub inliers: usize,
    /// Matches offered.
    pub matches: usize,
    /// RMS distance of the inliers after the fit (m).
    pub rms_m: f64,
}

/// The rigid motion taking `before[i]` to `after[i]`: the best 3-point hypothesis by inlier
/// count, then the least-squares fit on its inliers (repeated once on the refit's inliers).
///
/// # Errors
/// [`Error::Degenerate`] with fewer than 3 matches or when every hypothesis is degenerate
/// (collinear points).
pub fn estimate_motion(
    before: &[DVec3],
    after: &[DVec3],
    cfg: &RansacConfig,
) -> Result<MotionEstimate> {
    if before.len() != after.len() {
        return Err(Error::Input(format!(
            "{} points before, {} after",
            before.len(),
            after.len()
        )));
    }
    let n = before.len();
    if n < 3 {
        return Err(Error::Degenerate(format!(
            "a rigid motion needs at least 3 matches, got {n}"
        )));
    }
    let mut rng = fastrand::Rng::with_seed(cfg.seed);
    let mut best: Option<(usize, Pose)> = None;
    for _ in 0..cfg.iterations.max(1) {
        let idx = [rng.usize(..n), rng.usize(..n), rng.usize(..n)];
        if idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2] {
            continue;
        }
        let Ok(h) = fit(&idx.map(|i| before[i]), &idx.map(|i| after[i])) else {
            continue;
        };
        let count = inliers(&h, before, after, cfg.inlier_m).len();
        if best.is_none_or(|(c, _)| count > c) {
            best = Some((count, h));
        }
    }
    let (_, mut delta) = best.ok_or_else(|| {
        Error::Degenerate(format!("every RANSAC sample of {n} matches was degenerate"))
    })?;
    // Refit on the inliers twice: the second pass takes in matches the refit brought in.
    for _ in 0..2 {
        let keep = inliers(&delta, before, after, cfg.inlier_m);
        let (b, a): (Vec<DVec3>, Vec<DVec3>) = keep.iter().map(|&i| (before[i], after[i])).unzip();
        if let Ok(d) = fit(&b, &a) {
            delta = d;
        }
    }
    let keep = inliers(&delta, before, after, cfg.inlier_m);
    let sq: f64 = keep
        .iter()
        .map(|&i| (delta.transform_point(before[i]) - after[i]).length_squared())
        .sum();
    Ok(MotionEstimate {
        delta,
        inliers: keep.len(),
        matches: n,
        rms_m: (sq / keep.len().max(1) as f64).sqrt(),
    })
}

/// The least-squares rigid motion (SE(3) Umeyama).
fn fit(before: &[DVec3], after: &[DVec3]) -> Result<Pose> {
    let s =
        umeyama(before, after, AlignmentMode::Se3).map_err(|e| Error::Degenerate(e.to_string()))?;
    Ok(Pose {
        rotation: DQuat::from_mat3(&s.rotation).normalize(),
        translation: s.translation,
    })
}

/// The indices of the matches `delta` maps within `tol` of their partners.
pub(crate) fn inliers(delta: &Pose, before: &[DVec3], after: &[DVec3], tol: f64) -> Vec<usize> {
    let tol2 = tol * tol;
    (0..before.len())
        .filter(|&i| (delta.transform_point(before[i]) - after[i]).length_squared() <= tol2)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_core::Twist;

    fn cloud(n: usize, seed: u64) -> Vec<DVec3> {
        let mut rng = fastrand::Rng::with_seed(seed);
        (0..n)
            .map(|_| {
                DVec3::new(
                    rng.f64() * 0.4 - 0.2,
                    rng.f64() * 0.3 - 0.15,
                    2.0 + rng.f64() * 0.3,
                )
            })
            .collect()
    }

    fn motion() -> Pose {
        Pose::exp(Twist::from_array([0.03, -0.02, 0.05, 0.04, -0.1, 0.02]))
    }

    fn angle_between(a: &Pose, b: &Pose) -> f64 {
        (a.inverse() * *b).angle_rad()
    }

    #[test]
    fn exact_matches_give_the_motion_to_1e6() {
        let before = cloud(200, 1);
        let m = motion();
        let after: Vec<DVec3> = before.iter().map(|p| m.transform_point(*p)).collect();
        let e = estimate_motion(&before, &after, &RansacConfig::default()).unwrap();
        assert!((e.delta.translation - m.translation).length() < 1e-6);
        assert!(angle_between(&e.delta, &m) < 1e-6);
        assert_eq!(e.inliers, 200);
        assert!(e.rms_m < 1e-9);
    }

    #[test]
    fn thirty_percent_outliers_and_noise_stay_within_a_millimetre() {
        let before = cloud(300, 2);
        let m = motion();
        let mut rng = fastrand::Rng::with_seed(3);
        let mut noise = || (rng.f64() - 0.5) * 0.004;
        let mut after: Vec<DVec3> = before
            .iter()
            .map(|p| m.transform_point(*p) + DVec3::new(noise(), noise(), noise()))
            .collect();
        // 30 % gross outliers: flow that jumped to another surface, 5–30 cm away.
        let mut rng = fastrand::Rng::with_seed(4);
        for a in after.iter_mut().take(90) {
            let dir = DVec3::new(rng.f64() - 0.5, rng.f64() - 0.5, rng.f64() - 0.5).normalize();
            *a += dir * (0.05 + 0.25 * rng.f64());
        }
        let e = estimate_motion(&before, &after, &RansacConfig::default()).unwrap();
        assert!(
            (e.delta.translation - m.translation).length() < 1e-3,
            "{:?}",
            e.delta
        );
        assert!(angle_between(&e.delta, &m).to_degrees() < 0.2);
        assert!(e.inliers >= 205 && e.inliers <= 215, "{}", e.inliers);
    }

    #[test]
    fn too_few_or_collinear_matches_are_an_error() {
        let p = [DVec3::ZERO, DVec3::X];
        assert!(matches!(
            estimate_motion(&p, &p, &RansacConfig::default()),
            Err(Error::Degenerate(_))
        ));
        let line: Vec<DVec3> = (0..10).map(|i| DVec3::X * i as f64).collect();
        assert!(estimate_motion(&line, &line, &RansacConfig::default()).is_err());
        assert!(matches!(
            estimate_motion(&line, &line[..5], &RansacConfig::default()),
            Err(Error::Input(_))
        ));
    }
}
