//! Backward of [`crate::project`]: from a splat's screen-space gradient to the Gaussian's
//! parameters and to the camera pose.
//!
//! Chain: conic → Σ₂ (dΣ⁻¹ = −Σ⁻¹ dΣ Σ⁻¹) → (T = J W, Σ) with Σ₂ = T Σ Tᵀ → J and W →
//! camera-frame centre p and pose rotation; Σ = M Mᵀ, M = R S → scales and the quaternion.

use glam::{Mat3, Vec3, Vec4};

use super::rasterize::SplatGrad;
use crate::gaussians::SH_C0;
use crate::project::{ProjCamera, Projection};

/// Gradient of one Gaussian's parameters, plus what it contributes to the camera pose.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct GaussianGrad {
    pub mean: Vec3,
    pub log_scale: Vec3,
    /// (x, y, z, w), same order as glam's quaternion.
    pub rotation: Vec4,
    pub opacity_logit: f32,
    pub sh_dc: Vec3,
    /// Contribution to dL/dρ and dL/dφ of the left pose perturbation.
    pub pose_rho: Vec3,
    pub pose_phi: Vec3,
}

/// Symmetric 2×2 matrix `[[a, b], [b, c]]` embedded in a 3×3 with zero third row/column.
fn sym2(a: f32, b: f32, c: f32) -> Mat3 {
    Mat3::from_cols(Vec3::new(a, b, 0.0), Vec3::new(b, c, 0.0), Vec3::ZERO)
}

/// Chains a splat gradient back through the projection of one Gaussian.
pub(crate) fn project_backward(cam: &ProjCamera, pr: &Projection, v: &SplatGrad) -> GaussianGrad {
    let [v_mx, v_my, v_ca, v_cb, v_cc, v_o, v_r, v_g, v_b, v_depth] = *v;
    let s = &pr.splat;
    let p = pr.p_cam;
    let inv_z = 1.0 / p.z;
    let inv_z2 = inv_z * inv_z;

    // Conic → dilated screen covariance. The conic's b appears in both off-diagonal entries.
    let q = sym2(s.a, s.b, s.c);
    let v_sigma2 = -(q * sym2(v_ca, 0.5 * v_cb, v_cc) * q);
    // Σ₂ = T Σ Tᵀ with T = J W.
    let t = pr.jac * cam.rot;
    let m = pr.rot * Mat3::from_diagonal(pr.scale);
    let cov3 = m * m.transpose();
    let v_cov3 = t.transpose() * v_sigma2 * t;
    let v_t = 2.0 * v_sigma2 * t * cov3;
    let v_jac = v_t * cam.rot.transpose();
    let v_w = pr.jac.transpose() * v_t;

    // Camera-frame centre: through the projected centre, the depth and the Jacobian.
    let (fx, fy) = (cam.fx, cam.fy);
    let mut v_p = Vec3::new(
        v_mx * fx * inv_z,
        v_my * fy * inv_z,
        -(v_mx * fx * p.x + v_my * fy * p.y) * inv_z2 + v_depth,
    );
    v_p.z -= (v_jac.x_axis.x * fx + v_jac.y_axis.y * fy) * inv_z2;
    let (j02, j12) = (v_jac.z_axis.x, v_jac.z_axis.y);
    if pr.clamped[0] {
        // J02 = −fx·tx/z with tx fixed by the clamp.
        let tx = -pr.jac.z_axis.x * p.z / fx;
        v_p.z += j02 * fx * tx * inv_z2;
    } else {
        // J02 = −fx·x/z².
        v_p.x -= j02 * fx * inv_z2;
        v_p.z += j02 * 2.0 * fx * p.x * inv_z2 * inv_z;
    }
    if pr.clamped[1] {
        let ty = -pr.jac.z_axis.y * p.z / fy;
        v_p.z += j12 * fy * ty * inv_z2;
    } else {
        v_p.y -= j12 * fy * inv_z2;
        v_p.z += j12 * 2.0 * fy * p.y * inv_z2 * inv_z;
    }

    // Σ = M Mᵀ, M = R S.
    let v_m = 2.0 * v_cov3 * m;
    let rt_vm = pr.rot.transpose() * v_m;
    let v_scale = Vec3::new(rt_vm.x_axis.x, rt_vm.y_axis.y, rt_vm.z_axis.z);
    let v_rot = Mat3::from_cols(
        v_m.x_axis * pr.scale.x,
        v_m.y_axis * pr.scale.y,
        v_m.z_axis * pr.scale.z,
    );

    // Rotation pose part: W' = (I + [φ]×) W, so dL/dφ = vee of the antisymmetric part of
    // (dL/dW) Wᵀ; the centre moves by φ × p.
    let h = v_w * cam.rot.transpose();
    let pose_phi = Vec3::new(
        h.y_axis.z - h.z_axis.y,
        h.z_axis.x - h.x_axis.z,
        h.x_axis.y - h.y_axis.x,
    ) + p.cross(v_p);

    let clamp_mask = Vec3::select(pr.color_raw.cmpgt(Vec3::ZERO), Vec3::ONE, Vec3::ZERO);
    GaussianGrad {
        mean: cam.rot.transpose() * v_p,
        log_scale: v_scale * pr.scale,
        rotation: quat_backward(pr, v_rot),
        opacity_logit: v_o * s.opacity * (1.0 - s.opacity),
        sh_dc: Vec3::new(v_r, v_g, v_b) * clamp_mask * SH_C0,
        pose_rho: v_p,
        pose_phi,
    }
}

/// dL/dq (unnormalised quaternion) from dL/dR, R = R(q/|q|).
fn quat_backward(pr: &Projection, v_r: Mat3) -> Vec4 {
    let [x, y, z, w] = pr.q_unit.to_array();
    // g(i, j) = dL/dR_ij (row i, column j); glam stores columns.
    let g = |i: usize, j: usize| v_r.col(j)[i];
    let v_w = 2.0 * (x * (g(2, 1) - g(1, 2)) + y * (g(0, 2) - g(2, 0)) + z * (g(1, 0) - g(0, 1)));
    let v_x = 2.0 * (y * (g(0, 1) + g(1, 0)) + z * (g(0, 2) + g(2, 0)) + w * (g(2, 1) - g(1, 2)))
        - 4.0 * x * (g(1, 1) + g(2, 2));
    let v_y = 2.0 * (x * (g(0, 1) + g(1, 0)) + z * (g(1, 2) + g(2, 1)) + w * (g(0, 2) - g(2, 0)))
        - 4.0 * y * (g(0, 0) + g(2, 2));
    let v_z = 2.0 * (x * (g(0, 2) + g(2, 0)) + y * (g(1, 2) + g(2, 1)) + w * (g(1, 0) - g(0, 1)))
        - 4.0 * z * (g(0, 0) + g(1, 1));
    let v_unit = Vec4::new(v_x, v_y, v_z, v_w);
    let u = Vec4::new(x, y, z, w);
    (v_unit - u * u.dot(v_unit)) / pr.q_norm
}
