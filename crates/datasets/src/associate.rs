//! Timestamp association of two trajectories.
//!
//! - [`Association::Tum`]: TUM `associate.py` / `evaluate_ate.py`: every pair with
//!   |a − (b + offset)| < max_difference is a candidate; candidates are taken greedily in order
//!   of increasing difference, each timestamp used at most once.
//! - [`Association::Nearest`]: evo's `associate_trajectories`: for every timestamp of the
//!   trajectory with fewer poses, the nearest timestamp of the other (first one on ties) if
//!   within `max_difference` (inclusive); a pose of the longer trajectory can match twice.

/// How timestamps are paired.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Association {
    /// One-to-one greedy, strict `<` (TUM tools).
    Tum,
    /// Nearest neighbour from the shorter trajectory, inclusive `<=` (evo).
    Nearest,
}

/// Index pairs `(i_ref, i_est)` in order of the reference (TUM) or of the shorter trajectory
/// (evo), with `offset_s` added to the estimate's timestamps.
pub fn associate(
    reference: &[f64],
    estimate: &[f64],
    max_difference_s: f64,
    offset_s: f64,
    method: Association,
) -> Vec<(usize, usize)> {
    match method {
        Association::Tum => greedy(reference, estimate, max_difference_s, offset_s),
        Association::Nearest => {
            if reference.len() >= estimate.len() {
                nearest(estimate, reference, max_difference_s, -offset_s)
                    .into_iter()
                    .map(|(e, r)| (r, e))
                    .collect()
            } else {
                nearest(reference, estimate, max_difference_s, offset_s)
            }
        }
    }
}

/// For each `short[i]`, the first index of the nearest `long[j] + offset` (numpy's argmin;
/// a plain scan keeps exactly its tie rule and is fast enough for benchmark-sized inputs).
fn nearest(short: &[f64], long: &[f64], max_diff: f64, offset: f64) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (i, &s) in short.iter().enumerate() {
        let mut best: Option<(f64, usize)> = None;
        for (j, &t) in long.iter().enumerate() {
            let d = (t + offset - s).abs();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, j));
            }
        }
        if let Some((d, j)) = best
            && d <= max_diff
        {
            out.push((i, j));
        }
    }
    out
}

fn greedy(a: &[f64], b: &[f64], max_diff: f64, offset: f64) -> Vec<(usize, usize)> {
    let mut sorted_b: Vec<(f64, usize)> = b
        .iter()
        .enumerate()
        .map(|(j, &t)| (t + offset, j))
        .collect();
    sorted_b.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut candidates = Vec::new();
    for (i, &ta) in a.iter().enumerate() {
        let lo = sorted_b.partition_point(|x| x.0 <= ta - max_diff);
        for &(tb, j) in sorted_b[lo..].iter().take_while(|x| x.0 < ta + max_diff) {
            let d = (ta - tb).abs();
            if d < max_diff {
                candidates.push((d, i, j));
            }
        }
    }
    // Python sorts (diff, a, b) tuples: ties broken by the timestamps themselves.
    candidates.sort_by(|x, y| {
        x.0.total_cmp(&y.0)
            .then(a[x.1].total_cmp(&a[y.1]))
            .then(b[x.2].total_cmp(&b[y.2]))
    });
    let mut used_a = vec![false; a.len()];
    let mut used_b = vec![false; b.len()];
    let mut out = Vec::new();
    for (_, i, j) in candidates {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            out.push((i, j));
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_is_one_to_one_and_strict() {
        let a = [0.0, 1.0, 2.0];
        let b = [0.005, 0.006, 1.02, 2.0];
        assert_eq!(
            associate(&a, &b, 0.02, 0.0, Association::Tum),
            vec![(0, 0), (2, 3)]
        );
    }

    #[test]
    fn nearest_runs_over_the_shorter_trajectory() {
        let r = [0.0, 0.1, 0.2, 0.3];
        let e = [0.101, 0.299];
        assert_eq!(
            associate(&r, &e, 0.01, 0.0, Association::Nearest),
            vec![(1, 0), (3, 1)]
        );
        // Inclusive bound (use exactly representable numbers).
        assert_eq!(
            associate(&[0.0, 1.0], &[0.5], 0.5, 0.0, Association::Nearest),
            vec![(0, 0)]
        );
    }
}
