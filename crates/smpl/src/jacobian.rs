//! Analytic derivatives of the posed vertices and joints with respect to the fit's parameters,
//! which [`crate::fit`]'s Levenberg–Marquardt linearises: one pass over the observations
//! instead of two residual evaluations per parameter.
//!
//! Parameters, in the fit's packed order: root rotation g (3), translation t (3), the J − 1
//! joint rotations θ_m (3 each), then the β columns (none, or the model's B).
//!
//! - **Rotations.** A change δ of joint m's axis-angle θ_m turns R(θ_m) into
//!   R(θ_m)·exp([J_r(θ_m) δ]×), J_r the right Jacobian of SO(3). That is G_m ← G_m·Rot, which
//!   rotates everything below m (m included) about the posed joint P_m by the world axis
//!   ω = Q_m J_r(θ_m) δ, Q_m the joint frame's world rotation. A skinned vertex
//!   v = Σ_j w_j A_j ṽ therefore moves by ω × (Σ_{j below m} w_j A_j ṽ − W_m P_m), W_m the
//!   weight below m; a joint k moves by ω × (P_k − P_m) for every ancestor m of k. The pose
//!   blend shapes move ṽ by Σ_e ∂(R_m − I)_e/∂θ_m · P_e, skinned by Σ_j w_j Q_j.
//! - **Translation.** Every point moves with t (a vertex by its total weight).
//! - **Shape.** β moves the rest vertex by its shape direction S_b and the rest joints by
//!   the regressed directions ∂J̄/∂β_b; through P_k = P_parent + Q_parent (J̄_k − J̄_parent)
//!   that moves the posed joints, and A_j ṽ = Q_j (ṽ − J̄_j) + P_j gives the vertex.
//!
//! `fit`'s tests check all of it against central differences of the residuals.

use glam::{DMat3, DVec3};

use crate::lbs::Kinematics;
use crate::rotation::axis_angle_to_matrix;
use crate::{BodyModel, BodyPose};

/// Column of the first entry of joint `m`'s rotation (the root's is column 0, then the
/// translation's three, then the joints').
fn rotation_column(m: usize) -> usize {
    if m == 0 { 0 } else { 3 + 3 * m }
}

/// Column of the translation's first entry.
const TRANSLATION: usize = 3;

/// `[a]×`, the matrix of `b ↦ a × b`.
fn skew(a: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, a.z, -a.y),
        DVec3::new(-a.z, 0.0, a.x),
        DVec3::new(a.y, -a.x, 0.0),
    )
}

/// The right Jacobian of SO(3) at axis-angle `v`: exp(v + δ) ≈ exp(v)·exp(J_r(v) δ).
fn right_jacobian(v: DVec3) -> DMat3 {
    let a2 = v.length_squared();
    let a = a2.sqrt();
    // (1 − cos a)/a² and (a − sin a)/a³, by their series where the quotients lose digits.
    let (c1, c2) = if a < 1e-3 {
        (0.5 - a2 / 24.0, 1.0 / 6.0 - a2 / 120.0)
    } else {
        ((1.0 - a.cos()) / a2, (a - a.sin()) / (a2 * a))
    };
    let k = skew(v);
    DMat3::IDENTITY - c1 * k + c2 * (k * k)
}

/// The derivatives of one pose's vertices and joints, with what they share precomputed.
pub(crate) struct PoseDerivatives<'a> {
    model: &'a BodyModel,
    kin: &'a Kinematics,
    /// Per joint: Q_m J_r(θ_m), whose column e is the world rotation axis of a unit change of
    /// θ_m's entry e.
    axes: Vec<DMat3>,
    /// Per non-root joint and entry e of θ: ∂(R_m − I)/∂θ_{m,e} = R_m [J_r e_e]×, row-major as
    /// the pose blend shapes' features (empty without pose blend shapes).
    d_features: Vec<[[f64; 9]; 3]>,
    /// Per β column and joint: ∂J̄_k/∂β_b (rest joint) and ∂P_k/∂β_b (posed joint).
    d_rest_joints: Vec<Vec<DVec3>>,
    d_joints: Vec<Vec<DVec3>>,
    /// Each joint followed by its ancestors up to the root.
    chains: Vec<Vec<usize>>,
    /// Column of the first β: 6 + 3 (J − 1).
    first_beta: usize,
}

impl<'a> PoseDerivatives<'a> {
    /// Derivatives at `pose`, whose kinematics are `kin`, with `betas` β columns (0 or the
    /// model's B).
    pub(crate) fn new(
        model: &'a BodyModel,
        pose: &BodyPose,
        kin: &'a Kinematics,
        betas: usize,
    ) -> Self {
        let j = model.n_joints();
        let thetas: Vec<DVec3> = std::iter::once(pose.global_orient)
            .chain(pose.body_pose.iter().copied())
            .collect();
        let jr: Vec<DMat3> = thetas.iter().map(|t| right_jacobian(*t)).collect();
        let axes = (0..j).map(|m| kin.rotation(m) * jr[m]).collect();
        let d_features = if model.pose_dirs.is_empty() {
            Vec::new()
        } else {
            (1..j)
                .map(|m| {
                    let r = axis_angle_to_matrix(thetas[m]);
                    std::array::from_fn(|e| (r * skew(jr[m].col(e))).transpose().to_cols_array())
                })
                .collect()
        };
        let d_rest_joints: Vec<Vec<DVec3>> = (0..betas)
            .map(|b| {
                model
                    .joint_regressor
                    .iter()
                    .map(|row| {
                        row.iter()
                            .map(|(i, w)| *w * model.shape_direction(*i as usize, b))
                            .sum()
                    })
                    .collect()
            })
            .collect();
        let d_joints = d_rest_joints
            .iter()
            .map(|dj| {
                let mut dp: Vec<DVec3> = Vec::with_capacity(j);
                for k in 0..j {
                    dp.push(match model.parents[k] {
                        None => dj[k],
                        Some(p) => dp[p] + kin.rotation(p) * (dj[k] - dj[p]),
                    });
                }
                dp
            })
            .collect();
        let chains = (0..j)
            .map(|k| std::iter::successors(Some(k), |&m| model.parents[m]).collect::<Vec<_>>())
            .collect();
        Self {
            model,
            kin,
            axes,
            d_features,
            d_rest_joints,
            d_joints,
            chains,
            first_beta: 6 + 3 * (j - 1),
        }
    }

    /// Parameters per point.
    pub(crate) fn len(&self) -> usize {
        self.first_beta + self.d_joints.len()
    }

    /// ∂v/∂x of vertex `i`, whose rest position (shaped and pose-corrected) is `rest`, into
    /// `out` ([`Self::len`] entries).
    pub(crate) fn vertex(&self, i: usize, rest: DVec3, out: &mut [DVec3]) {
        let (model, kin) = (self.model, self.kin);
        let j = model.n_joints();
        out.fill(DVec3::ZERO);
        // Per joint m: Σ_{j below m} w_j A_j ṽ and W_m.
        let mut below = vec![(DVec3::ZERO, 0.0); j];
        let mut skinning = DMat3::ZERO;
        let mut total = 0.0;
        for &(k, w) in &model.weights[i] {
            let k = k as usize;
            let y = w * kin.skinning[k].transform_point3(rest);
            for &m in &self.chains[k] {
                below[m].0 += y;
                below[m].1 += w;
            }
            skinning += w * kin.rotation(k);
            total += w;
        }
        for (m, (sum, weight)) in below.iter().enumerate() {
            if *weight == 0.0 {
                continue;
            }
            let u = *sum - *weight * kin.position(m);
            let c = rotation_column(m);
            for e in 0..3 {
                out[c + e] = self.axes[m].col(e).cross(u);
            }
        }
        for e in 0..3 {
            out[TRANSLATION + e][e] = total;
        }
        if !self.d_features.is_empty() {
            let p = 9 * (j - 1);
            let dirs = &model.pose_dirs[i * 3 * p..(i + 1) * 3 * p];
            for (m, d) in self.d_features.iter().enumerate() {
                let c = rotation_column(m + 1);
                for (e, df) in d.iter().enumerate() {
                    let mut dv = DVec3::ZERO;
                    for (f, x) in df.iter().enumerate() {
                        let o = 9 * m + f;
                        dv += *x * DVec3::new(dirs[o], dirs[o + p], dirs[o + 2 * p]);
                    }
                    out[c + e] += skinning * dv;
                }
            }
        }
        for (b, (dj, dp)) in self.d_rest_joints.iter().zip(&self.d_joints).enumerate() {
            let s = model.shape_direction(i, b);
            out[self.first_beta + b] = model.weights[i]
                .iter()
                .map(|&(k, w)| {
                    let k = k as usize;
                    w * (kin.rotation(k) * (s - dj[k]) + dp[k])
                })
                .sum();
        }
    }

    /// ∂P_k/∂x of posed joint `k` into `out` ([`Self::len`] entries).
    pub(crate) fn joint(&self, k: usize, out: &mut [DVec3]) {
        let kin = self.kin;
        out.fill(DVec3::ZERO);
        let pk = kin.position(k);
        // A joint's own rotation turns its frame about itself: only its ancestors move it.
        for &m in &self.chains[k][1..] {
            let u = pk - kin.position(m);
            let c = rotation_column(m);
            for e in 0..3 {
                out[c + e] = self.axes[m].col(e).cross(u);
            }
        }
        for e in 0..3 {
            out[TRANSLATION + e][e] = 1.0;
        }
        for (b, dp) in self.d_joints.iter().enumerate() {
            out[self.first_beta + b] = dp[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_right_jacobian_matches_finite_differences_of_the_exponential() {
        let eps = 1e-6;
        for v in [
            DVec3::ZERO,
            DVec3::new(2e-4, -1e-4, 3e-4),
            DVec3::new(0.3, -1.1, 0.7),
            DVec3::new(-2.5, 0.4, 1.0),
        ] {
            let r = axis_angle_to_matrix(v);
            let jr = right_jacobian(v);
            for e in 0..3 {
                let mut d = DVec3::ZERO;
                d[e] = eps;
                // R(v)ᵀ·∂R/∂v_e is [J_r e_e]×; read its axis off the skew matrix.
                let dr = (axis_angle_to_matrix(v + d) - axis_angle_to_matrix(v - d)) * (0.5 / eps);
                let k = r.transpose() * dr;
                let axis = DVec3::new(k.y_axis.z, k.z_axis.x, k.x_axis.y);
                assert!(
                    (axis - jr.col(e)).length() < 1e-7,
                    "v {v} column {e}: {axis} vs {}",
                    jr.col(e)
                );
            }
        }
    }
}
