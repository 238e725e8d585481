//! Rigid poses (SE(3)) in double precision, with the one twist convention used everywhere.
//!
//! # Twist convention
//! A [`Twist`] ξ = (ρ, φ) holds the translational part ρ **first** and the rotational part φ
//! (axis × angle, radians) second. [`Pose::exp`] maps it to the rigid motion
//! `exp(ξ^) = [R(φ), V(φ) ρ; 0, 1]`, and [`Pose::log`] is its inverse on the principal branch
//! (|φ| < π).
//!
//! Pose gradients of the renderer are taken with respect to a **left** perturbation of
//! `camera_from_world`: `camera_from_world ← exp(ξ) · camera_from_world`, i.e. a small motion
//! expressed in the camera frame. A point in camera coordinates then moves by `ρ + φ × p`.

use glam::{DMat3, DMat4, DQuat, DVec3};

use crate::{Error, Result};

/// A twist ξ = (ρ, φ) ∈ se(3): translation part first, rotation part (axis × angle) second.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// ρ, the translational part (metres for small motions).
    pub rho: DVec3,
    /// φ, the rotational part: axis × angle in radians.
    pub phi: DVec3,
}

impl Twist {
    /// The zero twist.
    pub const ZERO: Self = Self {
        rho: DVec3::ZERO,
        phi: DVec3::ZERO,
    };

    /// From `[ρx, ρy, ρz, φx, φy, φz]`.
    pub fn from_array(a: [f64; 6]) -> Self {
        Self {
            rho: DVec3::new(a[0], a[1], a[2]),
            phi: DVec3::new(a[3], a[4], a[5]),
        }
    }

    /// To `[ρx, ρy, ρz, φx, φy, φz]`.
    pub fn to_array(self) -> [f64; 6] {
        [
            self.rho.x, self.rho.y, self.rho.z, self.phi.x, self.phi.y, self.phi.z,
        ]
    }
}

/// A rigid transform `a_from_b`: `p_a = rotation * p_b + translation`.
///
/// Name variables after what they map, e.g. `camera_from_world`, `world_from_camera`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pose {
    /// Unit quaternion (glam's x, y, z, w order).
    pub rotation: DQuat,
    /// Translation in metres.
    pub translation: DVec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl std::ops::Mul for Pose {
    type Output = Pose;
    /// Composition: `(a_from_b * b_from_c)` is `a_from_c`.
    fn mul(self, rhs: Pose) -> Pose {
        Pose {
            rotation: (self.rotation * rhs.rotation).normalize(),
            translation: self.rotation * rhs.translation + self.translation,
        }
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// From a rotation and translation; the quaternion is normalised.
    ///
    /// # Errors
    /// [`Error::InvalidPose`] when an entry is not finite or the quaternion has zero length.
    pub fn try_new(rotation: DQuat, translation: DVec3) -> Result<Self> {
        let n = rotation.length();
        if !(rotation.is_finite() && translation.is_finite()) {
            return Err(Error::InvalidPose {
                reason: format!("non-finite entries (q = {rotation:?}, t = {translation:?})"),
            });
        }
        if !(n > 1e-12) {
            return Err(Error::InvalidPose {
                reason: "rotation quaternion has zero length".into(),
            });
        }
        Ok(Self {
            rotation: rotation / n,
            translation,
        })
    }

    /// The inverse transform (`b_from_a` for `a_from_b`).
    pub fn inverse(&self) -> Self {
        let r = self.rotation.conjugate();
        Self {
            rotation: r,
            translation: -(r * self.translation),
        }
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// The 3×3 rotation matrix.
    pub fn rotation_matrix(&self) -> DMat3 {
        DMat3::from_quat(self.rotation)
    }

    /// The 4×4 homogeneous matrix.
    pub fn to_mat4(&self) -> DMat4 {
        DMat4::from_rotation_translation(self.rotation, self.translation)
    }

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }

    /// Rotation angle in radians, in [0, π].
    pub fn angle_rad(&self) -> f64 {
        let w = self.rotation.w.abs().min(1.0);
        2.0 * w.acos()
    }

    /// The SE(3) exponential of a twist (see the module docs for the convention).
    pub fn exp(xi: Twist) -> Self {
        let theta = xi.phi.length();
        let (rotation, v) = if theta < 1e-8 {
            // Second-order Taylor expansion keeps V accurate where the closed form divides by θ.
            let w = skew(xi.phi);
            (
                DQuat::from_xyzw(0.5 * xi.phi.x, 0.5 * xi.phi.y, 0.5 * xi.phi.z, 1.0).normalize(),
                DMat3::IDENTITY + w * 0.5 + w * w * (1.0 / 6.0),
            )
        } else {
            let w = skew(xi.phi);
            let a = (1.0 - theta.cos()) / (theta * theta);
            let b = (theta - theta.sin()) / (theta * theta * theta);
            (
                DQuat::from_scaled_axis(xi.phi),
                DMat3::IDENTITY + w * a + w * w * b,
            )
        };
        Self {
            rotation,
            translation: v * xi.rho,
        }
    }

    /// The SE(3) logarithm, inverse of [`Pose::exp`] for rotation angles below π.
    pub fn log(&self) -> Twist {
        // Take the quaternion with w ≥ 0 so the angle lies in [0, π].
        let q = if self.rotation.w < 0.0 {
            -self.rotation
        } else {
            self.rotation
        };
        let phi = q.to_scaled_axis();
        let theta = phi.length();
        let w = skew(phi);
        let v_inv = if theta < 1e-8 {
            DMat3::IDENTITY - w * 0.5 + w * w * (1.0 / 12.0)
        } else {
            let c = (1.0 - theta * theta.sin() / (2.0 * (1.0 - theta.cos()))) / (theta * theta);
            DMat3::IDENTITY - w * 0.5 + w * w * c
        };
        Twist {
            rho: v_inv * self.translation,
            phi,
        }
    }

    /// Applies a left perturbation: `exp(ξ) · self` (the renderer's pose-gradient convention).
    pub fn perturbed(&self, xi: Twist) -> Self {
        Self::exp(xi) * *self
    }
}

/// The cross-product matrix `[v]×` with `[v]× u = v × u`.
pub fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).length() < tol
    }

    #[test]
    fn exp_log_round_trip_including_small_angles() {
        for xi in [
            Twist::from_array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6]),
            Twist::from_array([1.0, 2.0, 3.0, 1e-10, 0.0, -1e-10]),
            Twist::from_array([0.0, 0.0, 0.0, 3.0, 0.1, 0.0]),
        ] {
            let back = Pose::exp(xi).log();
            assert!(close(back.rho, xi.rho, 1e-9), "{back:?} vs {xi:?}");
            assert!(close(back.phi, xi.phi, 1e-9), "{back:?} vs {xi:?}");
        }
    }

    #[test]
    fn exp_matches_matrix_exponential_series() {
        let xi = Twist::from_array([0.3, -0.1, 0.2, 0.5, 0.2, -0.4]);
        // exp of the 4×4 twist matrix by a long Taylor series.
        let mut m = DMat4::ZERO;
        let w = skew(xi.phi);
        m.x_axis = w.x_axis.extend(0.0);
        m.y_axis = w.y_axis.extend(0.0);
        m.z_axis = w.z_axis.extend(0.0);
        m.w_axis = xi.rho.extend(0.0);
        let mut term = DMat4::IDENTITY;
        let mut sum = DMat4::IDENTITY;
        for k in 1..30 {
            term = term * m * (1.0 / k as f64);
            sum += term;
        }
        let e = Pose::exp(xi).to_mat4();
        assert!(e.abs_diff_eq(sum, 1e-12), "{e:?} vs {sum:?}");
    }

    #[test]
    fn inverse_composes_to_identity() {
        let p = Pose::exp(Twist::from_array([0.3, 0.1, -2.0, 0.2, 0.9, 0.1]));
        let id = p * p.inverse();
        assert!(id.translation.length() < 1e-12);
        assert!(id.angle_rad() < 1e-7);
    }

    #[test]
    fn invalid_poses_are_errors() {
        assert!(Pose::try_new(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), DVec3::ZERO).is_err());
        assert!(Pose::try_new(DQuat::IDENTITY, DVec3::new(f64::NAN, 0.0, 0.0)).is_err());
    }
}
