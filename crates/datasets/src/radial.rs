//! Radial sensor corrections a camera file can give: the depth sensor's bowl-shaped depth
//! error (`depth_distortion`) and the colour lens's vignetting (`vignetting`). Both are a
//! factor 1 + c1·r² + c2·r⁴ per pixel of the raw image, r² = x² + y² in normalised
//! coordinates, applied when a frame is loaded and before any undistortion moves the pixels.

use std::ops::RangeInclusive;

use splat_core::{DepthImage, Intrinsics, RgbImage};

/// Every pixel (u, v) of an image of `k`, row-major, with its normalised coordinates (x, y).
pub(crate) fn normalised_pixels(k: Intrinsics) -> impl Iterator<Item = (u32, u32, f64, f64)> {
    (0..k.height).flat_map(move |v| {
        (0..k.width).map(move |u| {
            (
                u,
                v,
                (f64::from(u) - f64::from(k.cx)) / f64::from(k.fx),
                (f64::from(v) - f64::from(k.cy)) / f64::from(k.fy),
            )
        })
    })
}

/// 1 + c1·r² + c2·r⁴ at every pixel of an image of one camera, row-major.
#[derive(Clone, Debug, PartialEq)]
struct RadialFactor {
    factors: Vec<f32>,
    size: (u32, u32),
}

impl RadialFactor {
    /// The factor of the camera file's `key = [c1, c2]`, refused where it leaves `range`:
    /// outside it the coefficients describe no sensor, but a typo.
    fn try_new(
        intrinsics: Intrinsics,
        key: &str,
        [c1, c2]: [f64; 2],
        range: RangeInclusive<f64>,
    ) -> Result<Self, String> {
        if !(c1.is_finite() && c2.is_finite()) {
            return Err(format!("{key} = [{c1}, {c2}]: coefficients must be finite"));
        }
        let factors = normalised_pixels(intrinsics)
            .map(|(u, v, x, y)| {
                let r2 = x * x + y * y;
                let factor = 1.0 + r2 * (c1 + r2 * c2);
                if range.contains(&factor) {
                    Ok(factor as f32)
                } else {
                    Err(format!(
                        "{key} = [{c1}, {c2}] gives the factor {factor:.3} at pixel ({u}, {v}): it must stay in [{}, {}]",
                        range.start(),
                        range.end()
                    ))
                }
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            factors,
            size: (intrinsics.width, intrinsics.height),
        })
    }

    fn check_size(&self, size: (u32, u32), what: &str) {
        assert_eq!(
            size, self.size,
            "{what} applies to images of its camera's size"
        );
    }
}

/// A depth sensor's radial depth error, corrected: each raw depth is multiplied by
/// 1 + d1·r² + d2·r⁴ (`depth_distortion = [d1, d2]` in a camera file).
///
/// Why: structured-light and stereo depth cameras read a flat wall as a shallow bowl, by a few
/// per cent at the image's edges (Herrera et al., PAMI 2012; Teichman et al., RSS 2013). The
/// bowl turns with the camera, so a panning camera sees the room's geometry bend, and an
/// alignment that trusts the depth is pulled by it. docs/tracking.md ("Depth distortion") says
/// how the coefficient measured for the Bonn sequences was found and what it changes.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthCorrection(RadialFactor);

impl DepthCorrection {
    /// The correction `[d1, d2]` for images of `intrinsics`.
    ///
    /// # Errors
    /// A reason when a coefficient is not finite or the factor leaves [0.5, 2] somewhere in
    /// the image.
    pub fn try_new(intrinsics: Intrinsics, d: [f64; 2]) -> Result<Self, String> {
        RadialFactor::try_new(intrinsics, "depth_distortion", d, 0.5..=2.0).map(Self)
    }

    /// Corrects a raw depth image of the camera's size in place (0, no depth, stays 0).
    ///
    /// # Panics
    /// If `depth` is not the size the correction was made for.
    pub fn apply(&self, depth: &mut DepthImage) {
        self.0.check_size(depth.size(), "a depth correction");
        for (d, f) in depth.as_mut_slice().iter_mut().zip(&self.0.factors) {
            *d *= f;
        }
    }
}

/// The colour lens's vignetting, removed: each raw colour is divided by the relative
/// brightness V = 1 + v1·r² + v2·r⁴ the lens gives that pixel (`vignetting = [v1, v2]` in a
/// camera file), and clipped to 1, so a saturated pixel stays saturated.
///
/// Why: a lens darkens the image towards its edges. The darkening turns with the camera, so a
/// point seen near the centre and later near the edge changes its brightness, and a
/// photometric alignment that compares it with the map is pulled towards the motion that
/// keeps it where it was: it turns too little. A global gain and offset (the tracker's
/// exposure compensation) cannot take it out. docs/tracking.md ("Vignetting") says how the
/// coefficients measured for the Bonn sequences were found, from the images and a run's own
/// poses, and what they change.
#[derive(Clone, Debug, PartialEq)]
pub struct Vignetting(RadialFactor);

impl Vignetting {
    /// The vignetting `[v1, v2]` of images of `intrinsics`.
    ///
    /// # Errors
    /// A reason when a coefficient is not finite or V leaves [0.1, 2] somewhere in the image.
    pub fn try_new(intrinsics: Intrinsics, v: [f64; 2]) -> Result<Self, String> {
        RadialFactor::try_new(intrinsics, "vignetting", v, 0.1..=2.0).map(Self)
    }

    /// Removes the vignetting from a raw colour image of the camera's size in place.
    ///
    /// # Panics
    /// If `rgb` is not the size the vignetting was made for.
    pub fn apply(&self, rgb: &mut RgbImage) {
        self.0.check_size(rgb.size(), "a vignetting correction");
        for (c, v) in rgb.as_mut_slice().iter_mut().zip(&self.0.factors) {
            *c = c.map(|ch| (ch / v).min(1.0));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vignetting_brightens_the_edges_and_keeps_a_saturated_pixel_saturated() {
        // 4 × 2 pixels, fx = fy = 2, centre (1.5, 0.5): pixel (0, 0) has r² = 0.5625 + 0.0625.
        let k = Intrinsics::try_new(2.0, 2.0, 1.5, 0.5, 4, 2).unwrap();
        let v = Vignetting::try_new(k, [-0.4, 0.0]).unwrap();
        let mut rgb = RgbImage::new(4, 2, [0.5, 0.9, 0.0]);
        v.apply(&mut rgb);
        let factor = 1.0 - 0.4 * 0.625;
        let c = rgb.get(0, 0);
        assert!((c[0] - 0.5 / factor).abs() < 1e-6, "{c:?}");
        assert_eq!(c[1], 1.0, "0.9 / 0.75 = 1.2 is clipped");
        assert_eq!(c[2], 0.0);
    }

    #[test]
    fn a_factor_out_of_its_range_names_the_pixel() {
        let k = Intrinsics::try_new(2.0, 2.0, 1.5, 0.5, 4, 2).unwrap();
        let e = DepthCorrection::try_new(k, [2.0, 0.0]).unwrap_err();
        assert!(e.contains("(0, 0)") && e.contains("[0.5, 2]"), "{e}");
        assert!(Vignetting::try_new(k, [f64::INFINITY, 0.0]).is_err());
    }
}
