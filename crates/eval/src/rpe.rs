//! Relative pose error, as `evo_rpe` computes it.
//!
//! After association (and the alignment of [`RpeOptions::alignment`], which only matters for
//! Sim(3) scale), pose pairs (i, j) are chosen on the reference and the error of the relative
//! motion is `E = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)`, with Q the reference and P the estimate. Its
//! translation norm (metres) or rotation angle (degrees) is the per-pair error.
//!
//! Pair selection follows evo's `filter_pairs_by_*` on the **estimate's** poses, as evo does
//! unless `--pairs_from_reference` ([`RpeOptions::pairs_from_reference`]). In frames: indices
//! 0, Δ, 2Δ, … paired consecutively (`--all_pairs`: every (i, i+Δ)). In metres: a new pair
//! whenever the path since the last pair start reaches Δ (`--all_pairs`: for every i the j whose
//! path distance is nearest Δ, kept if within 10 % of Δ). Seconds are our addition (evo has no
//! time unit): a new pair whenever the time since the pair start reaches Δ.

use glam::DVec3;
use splat_core::Pose;

use crate::{
    AlignmentMode, Association, Error, ErrorStats, Result, Trajectory, associate, umeyama,
};

/// The unit of the RPE step Δ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Delta {
    /// Δ frames of the associated sequence.
    Frames(usize),
    /// Δ metres of reference path length.
    Metres(f64),
    /// Δ seconds of reference time.
    Seconds(f64),
}

/// Which part of the relative error is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RpeComponent {
    /// ‖t(E)‖, metres.
    Translation,
    /// angle(R(E)), degrees.
    RotationDeg,
}

/// Options of an RPE evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RpeOptions {
    /// Step between the poses of a pair.
    pub delta: Delta,
    /// Error component.
    pub component: RpeComponent,
    /// Every start index instead of non-overlapping steps (evo `--all_pairs`).
    pub all_pairs: bool,
    /// Choose pairs on the reference instead of the estimate (evo `--pairs_from_reference`).
    pub pairs_from_reference: bool,
    /// Alignment before measuring (only Sim(3) changes RPE, through the scale).
    pub alignment: AlignmentMode,
    /// Timestamp pairing.
    pub association: Association,
    /// Largest timestamp difference of a pair, seconds.
    pub max_difference_s: f64,
}

impl Default for RpeOptions {
    /// evo's defaults: Δ = 1 frame, translation, no alignment, nearest association, 0.01 s.
    fn default() -> Self {
        Self {
            delta: Delta::Frames(1),
            component: RpeComponent::Translation,
            all_pairs: false,
            pairs_from_reference: false,
            alignment: AlignmentMode::None,
            association: Association::Nearest,
            max_difference_s: 0.01,
        }
    }
}

fn index_pairs(
    reference: &[Pose],
    times: &[f64],
    delta: Delta,
    all_pairs: bool,
) -> Result<Vec<(usize, usize)>> {
    let n = reference.len();
    let mut out = Vec::new();
    match delta {
        Delta::Frames(d) => {
            if d == 0 {
                return Err(Error::Degenerate(
                    "RPE delta must be at least 1 frame".into(),
                ));
            }
            if all_pairs {
                out.extend((0..n.saturating_sub(d)).map(|i| (i, i + d)));
            } else {
                let ids: Vec<usize> = (0..n).step_by(d).collect();
                out.extend(ids.windows(2).map(|w| (w[0], w[1])));
            }
        }
        Delta::Metres(d) if all_pairs => {
            if !(d > 0.0) {
                return Err(Error::Degenerate(format!("RPE delta {d} must be positive")));
            }
            let mut path = vec![0.0];
            for j in 1..n {
                path.push(
                    path[j - 1]
                        + (reference[j].translation - reference[j - 1].translation).length(),
                );
            }
            for i in 0..n.saturating_sub(1) {
                let (j, err) = (i + 1..n).map(|j| (j, (path[j] - path[i] - d).abs())).fold(
                    (0, f64::INFINITY),
                    |best, c| if c.1 < best.1 { c } else { best },
                );
                if err <= 0.1 * d {
                    out.push((i, j));
                }
            }
        }
        Delta::Metres(d) | Delta::Seconds(d) => {
            if !(d > 0.0) {
                return Err(Error::Degenerate(format!("RPE delta {d} must be positive")));
            }
            let metres = matches!(delta, Delta::Metres(_));
            let starts: Vec<usize> = if all_pairs { (0..n).collect() } else { vec![0] };
            for s in starts {
                let mut first = s;
                let mut acc = 0.0;
                for j in s + 1..n {
                    acc = if metres {
                        acc + (reference[j].translation - reference[j - 1].translation).length()
                    } else {
                        times[j] - times[first]
                    };
                    if acc >= d {
                        out.push((first, j));
                        if all_pairs {
                            break;
                        }
                        first = j;
                        acc = 0.0;
                    }
                }
            }
        }
    }
    if out.is_empty() {
        return Err(Error::Degenerate(format!("no pose pairs {delta:?} apart")));
    }
    Ok(out)
}

/// RPE statistics of `estimate` against `reference`.
///
/// # Errors
/// [`Error::Degenerate`] when no timestamps pair up, no pose pairs are Δ apart, or the
/// alignment is undetermined.
pub fn rpe(reference: &Trajectory, estimate: &Trajectory, opts: &RpeOptions) -> Result<ErrorStats> {
    let pairs = associate(
        &reference.timestamps,
        &estimate.timestamps,
        opts.max_difference_s,
        0.0,
        opts.association,
    );
    if pairs.is_empty() {
        return Err(Error::Degenerate("no timestamps pair up".into()));
    }
    let refs: Vec<Pose> = pairs.iter().map(|&(i, _)| reference.poses[i]).collect();
    let times: Vec<f64> = pairs
        .iter()
        .map(|&(i, _)| reference.timestamps[i])
        .collect();
    let mut est: Vec<Pose> = pairs.iter().map(|&(_, j)| estimate.poses[j]).collect();
    if opts.alignment != AlignmentMode::None {
        let pe: Vec<DVec3> = est.iter().map(|p| p.translation).collect();
        let pr: Vec<DVec3> = refs.iter().map(|p| p.translation).collect();
        let s = umeyama(&pe, &pr, opts.alignment)?;
        let r = glam::DQuat::from_mat3(&s.rotation);
        for p in &mut est {
            *p = Pose {
                rotation: (r * p.rotation).normalize(),
                translation: s.apply(p.translation),
            };
        }
    }
    let chooser = if opts.pairs_from_reference {
        &refs
    } else {
        &est
    };
    let errors: Vec<f64> = index_pairs(chooser, &times, opts.delta, opts.all_pairs)?
        .into_iter()
        .map(|(i, j)| {
            let q = refs[i].inverse() * refs[j];
            let p = est[i].inverse() * est[j];
            let e = q.inverse() * p;
            match opts.component {
                RpeComponent::Translation => e.translation.length(),
                RpeComponent::RotationDeg => e.angle_rad().to_degrees(),
            }
        })
        .collect();
    ErrorStats::from_errors(&errors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn line(n: usize, step: f64) -> Trajectory {
        let mut t = Trajectory::default();
        for i in 0..n {
            let p = Pose::try_new(
                DQuat::from_rotation_z(0.01 * i as f64),
                DVec3::new(step * i as f64, 0.0, 0.0),
            )
            .unwrap();
            t.push(i as f64 * 0.1, p);
        }
        t
    }

    #[test]
    fn identical_trajectories_have_zero_rpe_and_drift_shows() {
        let gt = line(50, 0.1);
        let r = rpe(&gt, &gt, &RpeOptions::default()).unwrap();
        assert!(r.max < 1e-12);
        assert_eq!(r.pairs, 49);
        // An estimate that moves 10 % too far per step: error 0.01 m per 1-frame pair.
        let est = line(50, 0.11);
        let r = rpe(&gt, &est, &RpeOptions::default()).unwrap();
        assert!((r.mean - 0.01).abs() < 1e-9, "{}", r.mean);
        let rot = rpe(
            &gt,
            &est,
            &RpeOptions {
                component: RpeComponent::RotationDeg,
                ..RpeOptions::default()
            },
        )
        .unwrap();
        assert!(rot.max < 1e-9);
    }

    #[test]
    fn pair_selection_follows_evo() {
        let gt = line(10, 0.1);
        let times: Vec<f64> = gt.timestamps.clone();
        assert_eq!(
            index_pairs(&gt.poses, &times, Delta::Frames(3), false).unwrap(),
            vec![(0, 3), (3, 6), (6, 9)]
        );
        assert_eq!(
            index_pairs(&gt.poses, &times, Delta::Frames(8), true).unwrap(),
            vec![(0, 8), (1, 9)]
        );
        let by_path = index_pairs(&gt.poses, &times, Delta::Metres(0.25), false).unwrap();
        assert_eq!(by_path, vec![(0, 3), (3, 6), (6, 9)]);
        assert!(index_pairs(&gt.poses, &times, Delta::Frames(0), false).is_err());
        assert!(index_pairs(&gt.poses, &times, Delta::Seconds(5.0), false).is_err());
    }
}
