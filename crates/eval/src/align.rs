//! Least-squares similarity alignment of point sets (Umeyama 1991; Horn's closed form without
//! scale), as `evo` and TUM's `evaluate_ate.py` align trajectories.

use faer::Mat;
use glam::{DMat3, DVec3};

use crate::{Error, Result};

/// Which transform aligns the estimate to the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlignmentMode {
    /// Rotation + translation (evo `-a`, TUM `evaluate_ate.py`).
    Se3,
    /// Rotation + translation + scale (evo `-as`, monocular).
    Sim3,
    /// No alignment.
    None,
}

/// `reference ≈ scale · rotation · estimate + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Rotation matrix.
    pub rotation: DMat3,
    /// Translation.
    pub translation: DVec3,
    /// Scale (1 for SE(3)).
    pub scale: f64,
}

impl Similarity {
    /// The identity.
    pub const IDENTITY: Self = Self {
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
        scale: 1.0,
    };

    /// Applies the transform to a point.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.scale * (self.rotation * p) + self.translation
    }
}

/// The transform minimising Σ‖ref_i − (s R est_i + t)‖².
///
/// # Errors
/// [`Error::Degenerate`] for fewer than 3 pairs, or positions that are collinear (a straight
/// line or a point: the rotation about the line is then undetermined).
pub fn umeyama(
    estimate: &[DVec3],
    reference: &[DVec3],
    alignment: AlignmentMode,
) -> Result<Similarity> {
    assert_eq!(
        estimate.len(),
        reference.len(),
        "umeyama: point sets differ in length"
    );
    if alignment == AlignmentMode::None {
        return Ok(Similarity::IDENTITY);
    }
    let n = estimate.len();
    if n < 3 {
        return Err(Error::Degenerate(format!(
            "alignment needs at least 3 pairs, got {n}"
        )));
    }
    let mean = |v: &[DVec3]| v.iter().copied().sum::<DVec3>() / n as f64;
    let (mx, my) = (mean(estimate), mean(reference));
    let mut sigma_x = 0.0;
    let mut cov = Mat::<f64>::zeros(3, 3);
    for (x, y) in estimate.iter().zip(reference) {
        let (dx, dy) = (*x - mx, *y - my);
        sigma_x += dx.length_squared();
        for i in 0..3 {
            for j in 0..3 {
                cov[(i, j)] += dy[i] * dx[j];
            }
        }
    }
    sigma_x /= n as f64;
    cov /= faer::Scale(n as f64);
    let svd = cov
        .svd()
        .map_err(|e| Error::Degenerate(format!("SVD of the cross-covariance failed: {e:?}")))?;
    let d = svd.S().column_vector();
    let (u, v) = (svd.U(), svd.V());
    // Rank < 2: all positions (of either set) on one line.
    if !(d[1] > 1e-12 * d[0].max(1e-300)) {
        return Err(Error::Degenerate(
            "positions are collinear (or a single point): the alignment rotation is undetermined"
                .into(),
        ));
    }
    let to_glam = |m: faer::MatRef<f64>| {
        DMat3::from_cols(
            DVec3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
            DVec3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
            DVec3::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
        )
    };
    let (u, v) = (to_glam(u), to_glam(v));
    let mut s = DVec3::ONE;
    if u.determinant() * v.determinant() < 0.0 {
        s.z = -1.0;
    }
    let rotation = u * DMat3::from_diagonal(s) * v.transpose();
    let scale = if alignment == AlignmentMode::Sim3 {
        (d[0] * s.x + d[1] * s.y + d[2] * s.z) / sigma_x
    } else {
        1.0
    };
    Ok(Similarity {
        rotation,
        translation: my - scale * (rotation * mx),
        scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_similarity() {
        let pts: Vec<DVec3> = (0..20)
            .map(|i| {
                let t = i as f64 * 0.3;
                DVec3::new(t.sin(), (2.0 * t).cos(), 0.1 * t)
            })
            .collect();
        let r = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1);
        let t = DVec3::new(1.0, -2.0, 0.5);
        let reference: Vec<DVec3> = pts.iter().map(|p| 2.5 * (r * *p) + t).collect();
        let sim = umeyama(&pts, &reference, AlignmentMode::Sim3).unwrap();
        assert!((sim.scale - 2.5).abs() < 1e-10);
        assert!(sim.rotation.abs_diff_eq(r, 1e-10));
        assert!((sim.translation - t).length() < 1e-10);
    }

    #[test]
    fn straight_lines_are_a_clear_error() {
        let line: Vec<DVec3> = (0..10).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
        let e = umeyama(&line, &line, AlignmentMode::Se3)
            .unwrap_err()
            .to_string();
        assert!(e.contains("collinear"), "{e}");
        assert!(umeyama(&line[..2], &line[..2], AlignmentMode::Se3).is_err());
    }
}
