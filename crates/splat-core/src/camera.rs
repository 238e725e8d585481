//! Pinhole intrinsics and the rendering camera.
//!
//! Pixel convention (OpenCV's, which TUM, Bonn and COLMAP calibrations use): the centre of pixel
//! `(col, row)` has image coordinates `(col, row)`, and a camera-frame point `(x, y, z)` projects
//! to `u = fx·x/z + cx`, `v = fy·y/z + cy`. The camera looks along +z, x right, y down.

use glam::{Vec2, Vec3};

use crate::{Error, Pose, Result};

/// Pinhole intrinsics of an undistorted image of `width × height` pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Intrinsics {
    /// Validated intrinsics.
    ///
    /// # Errors
    /// [`Error::InvalidIntrinsics`] for non-finite or non-positive focal lengths, a non-finite
    /// principal point, or an empty image.
    pub fn try_new(fx: f32, fy: f32, cx: f32, cy: f32, width: u32, height: u32) -> Result<Self> {
        let bad = |reason: String| Err(Error::InvalidIntrinsics { reason });
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return bad(format!(
                "focal lengths must be finite and > 0 (fx {fx}, fy {fy})"
            ));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return bad(format!("principal point must be finite (cx {cx}, cy {cy})"));
        }
        if width == 0 || height == 0 {
            return bad(format!("image size must be non-zero ({width}×{height})"));
        }
        Ok(Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        })
    }

    /// The intrinsics of the `w × h` window at `(x0, y0)`: the same camera, its principal point
    /// moved into the window.
    pub fn cropped(&self, x0: u32, y0: u32, w: u32, h: u32) -> Self {
        Self {
            cx: self.cx - x0 as f32,
            cy: self.cy - y0 as f32,
            width: w,
            height: h,
            ..*self
        }
    }

    /// Intrinsics of the image downscaled by an integer `factor` (pyramid level), where each
    /// output pixel averages a `factor × factor` block (the trailing partial block is dropped).
    ///
    /// The half-pixel shift keeps pixel centres consistent: old coordinate `u` maps to
    /// `(u + 0.5) / factor − 0.5`.
    ///
    /// # Panics
    /// If `factor` is zero or larger than the image.
    pub fn downscaled(&self, factor: u32) -> Self {
        assert!(
            factor >= 1 && factor <= self.width && factor <= self.height,
            "downscale factor {factor} invalid for a {}×{} image",
            self.width,
            self.height
        );
        let s = factor as f32;
        Self {
            fx: self.fx / s,
            fy: self.fy / s,
            cx: (self.cx + 0.5) / s - 0.5,
            cy: (self.cy + 0.5) / s - 0.5,
            width: self.width / factor,
            height: self.height / factor,
        }
    }

    /// Projects a camera-frame point (z > 0) to pixel coordinates.
    pub fn project(&self, p: Vec3) -> Vec2 {
        Vec2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// Back-projects pixel coordinates at depth `z` (metres along the optical axis).
    pub fn unproject(&self, uv: Vec2, z: f32) -> Vec3 {
        Vec3::new(
            (uv.x - self.cx) / self.fx * z,
            (uv.y - self.cy) / self.fy * z,
            z,
        )
    }
}

/// What the renderer needs to know about a view: intrinsics and `camera_from_world`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Pinhole intrinsics (they also give the image size).
    pub intrinsics: Intrinsics,
    /// World-to-camera transform.
    pub camera_from_world: Pose,
}

impl Camera {
    /// A camera from intrinsics and the camera's pose in the world (`world_from_camera`).
    pub fn from_world_pose(intrinsics: Intrinsics, world_from_camera: Pose) -> Self {
        Self {
            intrinsics,
            camera_from_world: world_from_camera.inverse(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downscaling_keeps_pixel_centres_consistent() {
        let k = Intrinsics::try_new(500.0, 500.0, 319.5, 239.5, 640, 480).unwrap();
        let half = k.downscaled(2);
        assert_eq!((half.width, half.height), (320, 240));
        // The image centre stays the image centre.
        assert!((half.cx - 159.5).abs() < 1e-5 && (half.cy - 119.5).abs() < 1e-5);
        let p = Vec3::new(0.3, -0.2, 2.0);
        let full = k.project(p);
        let small = half.project(p);
        assert!(((full.x + 0.5) / 2.0 - 0.5 - small.x).abs() < 1e-4);
    }

    #[test]
    fn bad_intrinsics_are_errors() {
        assert!(Intrinsics::try_new(0.0, 1.0, 0.0, 0.0, 1, 1).is_err());
        assert!(Intrinsics::try_new(1.0, f32::NAN, 0.0, 0.0, 1, 1).is_err());
        assert!(Intrinsics::try_new(1.0, 1.0, 0.0, 0.0, 0, 1).is_err());
    }

    #[test]
    fn unproject_inverts_project() {
        let k = Intrinsics::try_new(517.3, 516.5, 318.6, 255.3, 640, 480).unwrap();
        let p = Vec3::new(0.4, 0.1, 1.7);
        let q = k.unproject(k.project(p), p.z);
        assert!((p - q).length() < 1e-5);
    }
}
