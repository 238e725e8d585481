//! EWA projection of 3D Gaussians to screen-space splats (3DGS §4, gsplat's `fully_fused_projection`).
//!
//! Per Gaussian: camera-frame centre `p = R μ + t`; covariance Σ = (R_g S)(R_g S)ᵀ;
//! screen covariance Σ₂ = J W Σ Wᵀ Jᵀ + 0.3·I (the 0.3 px² dilation of 3DGS/gsplat), with the
//! perspective Jacobian J evaluated at a centre clamped to 1.3× the field of view; conic = Σ₂⁻¹.
//! The footprint is the bounding box of the ellipse where `o·G ≥ α_min` (1/255 by default),
//! so it holds every pixel the Gaussian can contribute to and nothing is lost by skipping the
//! rest.

use glam::{Mat3, Quat, Vec3};

use crate::{Camera, PixelRect};

/// Default smallest α that is blended; smaller contributions are skipped (3DGS).
pub const DEFAULT_MIN_ALPHA: f32 = 1.0 / 255.0;
/// Screen-space dilation added to the covariance diagonal, px².
pub(crate) const DILATION: f32 = 0.3;
/// Field-of-view margin for the Jacobian clamp (gsplat uses 30 %).
const FOV_MARGIN: f32 = 0.3;

/// The camera in single precision, with derived clamp limits.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ProjCamera {
    /// Rotation of `camera_from_world` (W in the covariance formula).
    pub rot: Mat3,
    /// Translation of `camera_from_world`.
    pub trans: Vec3,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    lim_x_neg: f32,
    lim_x_pos: f32,
    lim_y_neg: f32,
    lim_y_pos: f32,
    pub near: f32,
    pub far: f32,
    /// Smallest blended α.
    pub min_alpha: f32,
}

impl ProjCamera {
    pub fn new(camera: &Camera, near: f32, far: f32, min_alpha: f32) -> Self {
        let k = camera.intrinsics;
        let pose = camera.camera_from_world;
        let (w, h) = (k.width as f32, k.height as f32);
        let tan_x = 0.5 * w / k.fx;
        let tan_y = 0.5 * h / k.fy;
        Self {
            rot: Mat3::from_quat(pose.rotation.as_quat()),
            trans: pose.translation.as_vec3(),
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            lim_x_neg: k.cx / k.fx + FOV_MARGIN * tan_x,
            lim_x_pos: (w - k.cx) / k.fx + FOV_MARGIN * tan_x,
            lim_y_neg: k.cy / k.fy + FOV_MARGIN * tan_y,
            lim_y_pos: (h - k.cy) / k.fy + FOV_MARGIN * tan_y,
            near,
            far,
            min_alpha,
        }
    }
}

/// What the blend loops read per Gaussian (48 bytes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Splat {
    /// Projected centre, pixels.
    pub mx: f32,
    pub my: f32,
    /// Conic (inverse screen covariance) `[[a, b], [b, c]]`.
    pub a: f32,
    pub b: f32,
    pub c: f32,
    /// Opacity o = sigmoid(logit).
    pub opacity: f32,
    /// View colour, clamped at 0 as in 3DGS.
    pub color: [f32; 3],
    /// Camera-frame z of the centre (the d_i of eq. 2).
    pub depth: f32,
    /// Padding to 48 bytes, kept zero.
    _pad: [f32; 2],
}

/// A Gaussian's footprint in pixels, inclusive bounds; empty when culled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Footprint {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Footprint {
    pub const EMPTY: Self = Self {
        x0: 0,
        y0: 0,
        x1: -1,
        y1: -1,
    };

    pub fn is_empty(&self) -> bool {
        self.x1 < self.x0 || self.y1 < self.y0
    }
}

/// Everything the forward pass computes for one Gaussian; the backward pass recomputes it
/// instead of storing it (it is cheap next to the blend loops).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Projection {
    /// Camera-frame centre.
    pub p_cam: Vec3,
    /// Normalised rotation quaternion and its norm before normalisation.
    pub q_unit: Quat,
    pub q_norm: f32,
    /// Rotation matrix of the Gaussian and its scales.
    pub rot: Mat3,
    pub scale: Vec3,
    /// Perspective Jacobian (third row zero) and whether each of x/z, y/z was clamped.
    pub jac: Mat3,
    pub clamped: [bool; 2],
    /// Dilated screen covariance `[[a, b], [b, c]]` and its conic.
    pub cov2: [f32; 3],
    pub splat: Splat,
    /// Colour before the clamp at 0 (for the backward mask).
    pub color_raw: Vec3,
}

/// Projects one Gaussian; `None` when it is culled (behind the near plane, beyond the far
/// plane, degenerate, transparent, or non-finite).
pub(crate) fn project_gaussian(
    cam: &ProjCamera,
    mean: Vec3,
    log_scale: Vec3,
    rotation: Quat,
    opacity_logit: f32,
    sh_dc: Vec3,
) -> Option<Projection> {
    let p = cam.rot * mean + cam.trans;
    // Positive comparisons so that NaN culls.
    if !(p.z > cam.near && p.z < cam.far && p.x.is_finite() && p.y.is_finite()) {
        return None;
    }
    let opacity = crate::gaussians::sigmoid(opacity_logit);
    if !(opacity >= cam.min_alpha) {
        return None;
    }
    let q_norm = rotation.length();
    if !(q_norm > 1e-12 && q_norm.is_finite()) {
        return None;
    }
    let q_unit = rotation / q_norm;
    let scale = log_scale.exp();
    if !scale.is_finite() {
        return None;
    }
    let rot = Mat3::from_quat(q_unit);
    // Σ = M Mᵀ with M = R S, so Σ₂ = (T M)(T M)ᵀ: one product fewer than forming Σ.
    let m = Mat3::from_cols(
        rot.x_axis * scale.x,
        rot.y_axis * scale.y,
        rot.z_axis * scale.z,
    );

    let inv_z = 1.0 / p.z;
    let ux = p.x * inv_z;
    let uy = p.y * inv_z;
    let tx = ux.clamp(-cam.lim_x_neg, cam.lim_x_pos);
    let ty = uy.clamp(-cam.lim_y_neg, cam.lim_y_pos);
    let clamped = [tx != ux, ty != uy];
    let jac = Mat3::from_cols(
        Vec3::new(cam.fx * inv_z, 0.0, 0.0),
        Vec3::new(0.0, cam.fy * inv_z, 0.0),
        Vec3::new(-cam.fx * tx * inv_z, -cam.fy * ty * inv_z, 0.0),
    );
    let tm = jac * cam.rot * m;
    let s2 = tm * tm.transpose();
    let a = s2.x_axis.x + DILATION;
    let b = s2.y_axis.x;
    let c = s2.y_axis.y + DILATION;
    let det = a * c - b * b;
    if !(det > 0.0 && det.is_finite()) {
        return None;
    }
    let inv_det = 1.0 / det;

    let mx = cam.fx * ux + cam.cx;
    let my = cam.fy * uy + cam.cy;
    let color_raw = Vec3::splat(0.5) + crate::gaussians::SH_C0 * sh_dc;
    let color = color_raw.max(Vec3::ZERO);
    if !(mx.is_finite() && my.is_finite() && color.is_finite()) {
        return None;
    }
    Some(Projection {
        p_cam: p,
        q_unit,
        q_norm,
        rot,
        scale,
        jac,
        clamped,
        cov2: [a, b, c],
        splat: Splat {
            mx,
            my,
            a: c * inv_det,
            b: -b * inv_det,
            c: a * inv_det,
            opacity,
            color: color.to_array(),
            depth: p.z,
            _pad: [0.0; 2],
        },
        color_raw,
    })
}

/// The pixels where `o·G ≥ min_alpha`, boxed and clipped to `region`.
pub(crate) fn footprint(proj: &Projection, region: PixelRect, min_alpha: f32) -> Footprint {
    let s = &proj.splat;
    // o·exp(−r²/2) = α_min  ⇔  r² = 2 ln(o/α_min); the ellipse {dᵀΣ₂⁻¹d ≤ r²} spans
    // ±sqrt(r²·Σ₂ₓₓ) in x and ±sqrt(r²·Σ₂ᵧᵧ) in y.
    let r2 = 2.0 * (s.opacity / min_alpha).ln();
    let rx = (r2 * proj.cov2[0]).sqrt();
    let ry = (r2 * proj.cov2[2]).sqrt();
    if !(rx.is_finite() && ry.is_finite()) {
        return Footprint::EMPTY;
    }
    // `as i32` saturates, so centres far off-screen give an empty box, not overflow.
    let x0 = ((s.mx - rx).ceil() as i32).max(region.x as i32);
    let x1 = ((s.mx + rx).floor() as i32).min((region.x + region.width) as i32 - 1);
    let y0 = ((s.my - ry).ceil() as i32).max(region.y as i32);
    let y1 = ((s.my + ry).floor() as i32).min((region.y + region.height) as i32 - 1);
    Footprint { x0, y0, x1, y1 }
}
