//! The real-scale rule of §IV-A1: a regressor's root translation t_root is up to scale; the
//! 2-D root joint back-projected with its measured depth gives r, the real translation from
//! the SMPL frame to the camera, and the mesh is rescaled by ‖r‖ / ‖t_root‖.

use glam::{DVec2, DVec3};
use splat_core::Intrinsics;

use crate::{Error, Result};

/// The 3-D root joint r in the camera frame from its pixel and depth (metres).
///
/// # Errors
/// A depth that is not positive and finite, or a pixel outside the image.
pub fn root_from_depth(k: &Intrinsics, pixel: DVec2, depth_m: f64) -> Result<DVec3> {
    if !(depth_m > 0.0 && depth_m.is_finite()) {
        return Err(Error::Invalid(format!(
            "root depth {depth_m} m: no valid depth at the root joint"
        )));
    }
    let (w, h) = (f64::from(k.width), f64::from(k.height));
    if !(pixel.x >= 0.0 && pixel.y >= 0.0 && pixel.x < w && pixel.y < h) {
        return Err(Error::Invalid(format!(
            "root pixel ({}, {}) outside the {w}×{h} image",
            pixel.x, pixel.y
        )));
    }
    Ok(DVec3::new(
        (pixel.x - f64::from(k.cx)) / f64::from(k.fx) * depth_m,
        (pixel.y - f64::from(k.cy)) / f64::from(k.fy) * depth_m,
        depth_m,
    ))
}

/// The scale ratio ‖r‖ / ‖t_root‖.
///
/// # Errors
/// A zero or non-finite translation.
pub fn real_scale(root: DVec3, t_root: DVec3) -> Result<f64> {
    let (a, b) = (root.length(), t_root.length());
    if !(b > 1e-9 && a.is_finite() && b.is_finite()) {
        return Err(Error::Invalid(format!(
            "cannot rescale: ‖r‖ = {a}, ‖t_root‖ = {b}"
        )));
    }
    Ok(a / b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_body_regressed_at_half_size_is_scaled_back() {
        let k = Intrinsics::try_new(500.0, 500.0, 320.0, 240.0, 640, 480).unwrap();
        let truth = DVec3::new(0.3, -0.1, 2.5);
        let pixel = DVec2::new(320.0 + 500.0 * 0.3 / 2.5, 240.0 - 500.0 * 0.1 / 2.5);
        let r = root_from_depth(&k, pixel, 2.5).unwrap();
        assert!((r - truth).length() < 1e-6);
        // A regressor that sees a body twice as small at half the distance.
        assert!((real_scale(r, truth * 0.5).unwrap() - 2.0).abs() < 1e-6);
        assert!(root_from_depth(&k, pixel, 0.0).is_err());
        assert!(root_from_depth(&k, DVec2::new(-1.0, 5.0), 1.0).is_err());
        assert!(real_scale(r, DVec3::ZERO).is_err());
    }
}
