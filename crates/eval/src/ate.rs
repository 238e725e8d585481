//! Absolute trajectory error: associate, align, and the statistics of the translation error,
//! equal to `evo_ape … ` (translation part) and TUM's `evaluate_ate.py`.

use glam::DVec3;

use crate::{
    AlignmentMode, Association, Error, Result, Similarity, Trajectory, associate, umeyama,
};

/// Options of an ATE evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AteOptions {
    /// Alignment of the estimate onto the reference.
    pub alignment: AlignmentMode,
    /// Timestamp pairing.
    pub association: Association,
    /// Largest timestamp difference of a pair, seconds (evo's default 0.01; TUM's 0.02).
    pub max_difference_s: f64,
    /// Added to the estimate's timestamps before pairing.
    pub offset_s: f64,
}

impl AteOptions {
    /// `evo_ape tum GT EST -a`: SE(3) alignment, evo's nearest association within 0.01 s.
    pub const EVO: Self = Self {
        alignment: AlignmentMode::Se3,
        association: Association::Nearest,
        max_difference_s: 0.01,
        offset_s: 0.0,
    };

    /// TUM's `evaluate_ate.py` (the convention of the paper's tables and the dynamic-SLAM
    /// literature): SE(3) alignment, one-to-one greedy association within 0.02 s.
    pub const TUM: Self = Self {
        alignment: AlignmentMode::Se3,
        association: Association::Tum,
        max_difference_s: 0.02,
        offset_s: 0.0,
    };
}

impl Default for AteOptions {
    /// [`AteOptions::EVO`], evo's defaults with `-a`.
    fn default() -> Self {
        Self::EVO
    }
}

/// Statistics of the per-pair translation errors, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorStats {
    /// Matched pairs.
    pub pairs: usize,
    /// sqrt(mean(e²)).
    pub rmse: f64,
    /// mean(e).
    pub mean: f64,
    /// Median (mean of the two middle values for an even count, as numpy).
    pub median: f64,
    /// Population standard deviation (numpy's `std`).
    pub std: f64,
    /// Smallest error.
    pub min: f64,
    /// Largest error.
    pub max: f64,
    /// Σ e².
    pub sse: f64,
}

impl ErrorStats {
    /// Statistics of `errors`.
    ///
    /// # Errors
    /// [`Error::Degenerate`] for an empty list.
    pub fn from_errors(errors: &[f64]) -> Result<Self> {
        let n = errors.len();
        if n == 0 {
            return Err(Error::Degenerate(
                "no error values (no matched pairs)".into(),
            ));
        }
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n as f64;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n as f64;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Ok(Self {
            pairs: n,
            rmse: (sse / n as f64).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[n - 1],
            sse,
        })
    }
}

/// The result of an ATE evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Ate {
    /// Error statistics.
    pub stats: ErrorStats,
    /// The alignment applied to the estimate.
    pub alignment: Similarity,
    /// Matched `(reference index, estimate index)` pairs.
    pub pairs: Vec<(usize, usize)>,
    /// Per-pair translation errors, metres.
    pub errors: Vec<f64>,
}

/// The `(reference index, estimate index)` pairs of two trajectories by `opts`' association.
pub(crate) fn pairs(
    reference: &Trajectory,
    estimate: &Trajectory,
    opts: &AteOptions,
) -> Vec<(usize, usize)> {
    associate(
        &reference.timestamps,
        &estimate.timestamps,
        opts.max_difference_s,
        opts.offset_s,
        opts.association,
    )
}

/// ATE of `estimate` against `reference` over camera (or body-root) positions.
///
/// # Errors
/// [`Error::Degenerate`] when no timestamps pair up, or the alignment is undetermined.
pub fn ate(reference: &Trajectory, estimate: &Trajectory, opts: &AteOptions) -> Result<Ate> {
    let pairs = pairs(reference, estimate, opts);
    if pairs.is_empty() {
        return Err(Error::Degenerate(format!(
            "no timestamps pair up within {} s (reference {}, estimate {} poses)",
            opts.max_difference_s,
            reference.len(),
            estimate.len()
        )));
    }
    let est: Vec<DVec3> = pairs
        .iter()
        .map(|&(_, j)| estimate.poses[j].translation)
        .collect();
    let refs: Vec<DVec3> = pairs
        .iter()
        .map(|&(i, _)| reference.poses[i].translation)
        .collect();
    let alignment = umeyama(&est, &refs, opts.alignment)?;
    let errors: Vec<f64> = est
        .iter()
        .zip(&refs)
        .map(|(e, r)| (alignment.apply(*e) - *r).length())
        .collect();
    Ok(Ate {
        stats: ErrorStats::from_errors(&errors)?,
        alignment,
        pairs,
        errors,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;
    use splat_core::Pose;

    fn helix(n: usize) -> Trajectory {
        let mut t = Trajectory::default();
        for i in 0..n {
            let a = i as f64 * 0.1;
            t.push(
                i as f64 * 0.033,
                Pose::try_new(
                    DQuat::from_rotation_z(a),
                    DVec3::new(a.cos(), a.sin(), 0.05 * a),
                )
                .unwrap(),
            );
        }
        t
    }

    #[test]
    fn a_rigid_offset_vanishes_after_alignment() {
        let gt = helix(100);
        let m = Pose::try_new(DQuat::from_rotation_y(0.4), DVec3::new(1.0, 2.0, 3.0)).unwrap();
        let mut est = gt.clone();
        est.poses.iter_mut().for_each(|p| *p = m * *p);
        let r = ate(&gt, &est, &AteOptions::default()).unwrap();
        assert_eq!(r.stats.pairs, 100);
        assert!(r.stats.rmse < 1e-9, "{}", r.stats.rmse);
        let raw = ate(
            &gt,
            &est,
            &AteOptions {
                alignment: AlignmentMode::None,
                ..AteOptions::default()
            },
        )
        .unwrap();
        assert!(raw.stats.rmse > 1.0);
    }

    #[test]
    fn statistics_follow_numpy() {
        let s = ErrorStats::from_errors(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.median, 2.5);
        assert!((s.rmse - (7.5f64).sqrt()).abs() < 1e-12);
        assert!((s.std - (1.25f64).sqrt()).abs() < 1e-12);
        assert_eq!((s.min, s.max, s.sse), (1.0, 4.0, 30.0));
        assert!(ErrorStats::from_errors(&[]).is_err());
    }

    #[test]
    fn disjoint_timestamps_are_an_error() {
        let gt = helix(10);
        let mut est = helix(10);
        est.timestamps.iter_mut().for_each(|t| *t += 100.0);
        assert!(ate(&gt, &est, &AteOptions::default()).is_err());
    }
}
