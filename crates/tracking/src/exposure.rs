//! Exposure compensation: the gain that brings the observed luminance to the map's, fitted
//! before each alignment.
//!
//! Auto-exposure cameras (the Kinect and Xtion of TUM and Bonn, RealSense) re-expose when a
//! bright or dark body fills the view: on Bonn `crowd` the static pixels come out up to 24 %
//! darker than the map while a pale sweater passes. The photometric residual of eq. 13 then
//! sees a bias of several noise scales everywhere, and what is left to move the pose is that
//! bias along image edges, not their misalignment. DSO (Engel et al., 2018) models the same
//! with a brightness transfer per frame.
//!
//! Here the transfer is affine, `gain · I + bias`, and it is found by matching the two
//! luminance distributions of the pixels the map and the frame both show at the start pose:
//! the gain is the ratio of their standard deviations, the bias matches their means.
//! A least-squares fit of the map's pixels on the frame's would be pulled towards a gain
//! below 1 by whatever differs pixel by pixel (the start pose's misalignment, the map's blur):
//! on the synthetic `crowd`, whose exposure never changes, it gave 0.84–0.96. Moments of the
//! two sets do not see a misalignment (a shift moves pixels, not their distribution), and
//! unlike quantiles they are continuous in the pixels, so that a rounding difference in the
//! render (the wgpu backend's) changes the transfer by as little. They do see what the map
//! does not show (see the tests), so the dynamic masks matter here as everywhere in
//! tracking. The measured effect on the sequences is in `docs/tracking.md`.

use splat_core::{DepthImage, Image, RgbImage};

/// An affine brightness transfer `gain · I + bias` (luminance in [0, 1]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Exposure {
    /// Multiplicative part.
    pub gain: f32,
    /// Additive part, luminance.
    pub bias: f32,
}

impl Default for Exposure {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Pixel pairs a fit needs; fewer say too little about a whole frame's exposure.
const MIN_PAIRS: usize = 500;
/// Luminance beyond which a pixel is clipped (black or saturated) and follows no transfer.
const CLIPPED: f32 = 0.01;
/// Gains outside this range are not exposure changes but a view the map does not explain;
/// such a fit is not applied.
const GAIN_RANGE: (f32, f32) = (0.5, 2.0);

impl Exposure {
    /// No change.
    pub const IDENTITY: Self = Self {
        gain: 1.0,
        bias: 0.0,
    };

    /// Applies the transfer to every pixel.
    pub fn apply(&self, img: &Image<f32>) -> Image<f32> {
        let data = img
            .as_slice()
            .iter()
            .map(|&v| self.gain * v + self.bias)
            .collect();
        Image::from_vec(img.width(), img.height(), data).expect("same size")
    }

    /// Applies the transfer to each colour channel, clamped to [0, 1]: the luminance
    /// ([`crate::pyramid::luminance`]) is a convex blend of the channels, so its transfer is this one's.
    /// Maps fitted from a frame brought so keep the map's exposure instead of the frame's.
    pub fn apply_rgb(&self, rgb: &RgbImage) -> RgbImage {
        let data = rgb
            .as_slice()
            .iter()
            .map(|p| p.map(|c| (self.gain * c + self.bias).clamp(0.0, 1.0)))
            .collect();
        Image::from_vec(rgb.width(), rgb.height(), data).expect("same size")
    }

    /// The most it moves a luminance in [0.1, 0.9] (the range of an exposed scene; affine,
    /// so the most is at an end).
    pub fn largest_change(&self) -> f32 {
        [0.1f32, 0.9]
            .map(|v| (self.gain * v + self.bias - v).abs())
            .into_iter()
            .fold(0.0, f32::max)
    }

    /// The transfer that maps `observed` onto `model`, over the pixels where both have depth
    /// (`observed_depth`, `model_depth` > 0) and neither is clipped: the gain matches the
    /// standard deviations, the bias the means.
    ///
    /// `None` with fewer than 500 such pixels, or when the gain falls outside [0.5, 2].
    pub fn fit(
        observed: &Image<f32>,
        observed_depth: &DepthImage,
        model: &Image<f32>,
        model_depth: &DepthImage,
    ) -> Option<Self> {
        let (o, m): (Vec<f32>, Vec<f32>) = observed
            .as_slice()
            .iter()
            .zip(observed_depth.as_slice())
            .zip(model.as_slice().iter().zip(model_depth.as_slice()))
            .filter(|((o, od), (m, md))| {
                **od > 0.0 && **md > 0.0 && unclipped(**o) && unclipped(**m)
            })
            .map(|((o, _), (m, _))| (*o, *m))
            .unzip();
        if o.len() < MIN_PAIRS {
            return None;
        }
        let ((mo, so), (mm, sm)) = (moments(&o), moments(&m));
        let g = sm / so;
        let (gain, bias) = (g as f32, (mm - g * mo) as f32);
        (GAIN_RANGE.0..=GAIN_RANGE.1)
            .contains(&gain)
            .then_some(Self { gain, bias })
    }
}

/// Mean and standard deviation.
fn moments(v: &[f32]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let var = v
        .iter()
        .map(|&x| (f64::from(x) - mean).powi(2))
        .sum::<f64>()
        / n;
    (mean, var.sqrt())
}

fn unclipped(v: f32) -> bool {
    v > CLIPPED && v < 1.0 - CLIPPED
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    const W: u32 = 160;
    const H: u32 = 120;

    /// A textured view of whole periods, shifted right by `shift` pixels (wrapping round).
    fn texture(shift: u32) -> Image<f32> {
        let tau = std::f32::consts::TAU;
        let mut img = Image::new(W, H, 0.0f32);
        for y in 0..H {
            for x in 0..W {
                let u = ((x + W - shift) % W) as f32 / W as f32;
                let t = (4.0 * tau * u).sin() * (2.0 * tau * y as f32 / H as f32).cos();
                *img.get_mut(x, y) = 0.2 + 0.6 * (0.5 + 0.5 * t);
            }
        }
        img
    }

    fn depth() -> DepthImage {
        Image::new(W, H, 1.5f32)
    }

    /// `model` re-exposed by 0.8·I + 0.05, with `percent` of the pixels replaced by random
    /// luminance (what the map does not show: a missed person, a ghost).
    fn re_exposed(model: &Image<f32>, percent: u32) -> Image<f32> {
        let mut observed = Exposure {
            gain: 0.8,
            bias: 0.05,
        }
        .apply(model);
        for i in 0..W * H * percent / 100 {
            let (x, y) = ((i * 7919) % W, (i * 104_729 / W) % H);
            *observed.get_mut(x, y) = 0.05 + 0.9 * ((i % 13) as f32 / 13.0);
        }
        observed
    }

    #[test]
    fn recovers_an_exposure_change() {
        let model = texture(0);
        // The inverse of 0.8·I + 0.05 is 1.25·I − 0.0625.
        let exact = Exposure::fit(&re_exposed(&model, 0), &depth(), &model, &depth()).unwrap();
        assert!(
            (exact.gain - 1.25).abs() < 1e-3 && (exact.bias + 0.0625).abs() < 1e-3,
            "{exact:?}"
        );
        // Outliers widen the observed spread: 5 % of them move the gain by 8 % here.
        let rough = Exposure::fit(&re_exposed(&model, 5), &depth(), &model, &depth()).unwrap();
        assert!(
            (rough.gain - 1.25).abs() < 0.12 && (rough.bias + 0.0625).abs() < 0.06,
            "{rough:?}"
        );
    }

    #[test]
    fn a_misaligned_view_of_equal_exposure_gives_the_identity() {
        // The map's render 3 pixels off the frame, as at a start pose.
        let fit = Exposure::fit(&texture(0), &depth(), &texture(3), &depth()).unwrap();
        assert!(
            (fit.gain - 1.0).abs() < 0.01 && fit.bias.abs() < 0.005,
            "{fit:?}"
        );
    }

    #[test]
    fn the_largest_change_is_at_an_end_of_the_range() {
        let e = Exposure {
            gain: 1.1,
            bias: -0.05,
        };
        // 0.1 → 0.06, 0.9 → 0.94.
        assert!((e.largest_change() - 0.04).abs() < 1e-6);
        assert_eq!(Exposure::IDENTITY.largest_change(), 0.0);
    }

    #[test]
    fn too_few_pixels_or_an_implausible_gain_give_no_fit() {
        let view = texture(0);
        let no_depth = Image::new(W, H, 0.0f32);
        assert_eq!(Exposure::fit(&view, &no_depth, &view, &depth()), None);
        let dark = Exposure {
            gain: 0.1,
            bias: 0.0,
        }
        .apply(&view);
        assert_eq!(Exposure::fit(&dark, &depth(), &view, &depth()), None);
    }

    #[test]
    fn the_colour_transfer_moves_the_luminance_as_the_luminance_transfer_does() {
        let e = Exposure {
            gain: 1.2,
            bias: -0.03,
        };
        let rgb = Image::from_vec(
            3,
            1,
            vec![[0.2, 0.5, 0.7], [0.8, 0.1, 0.4], [0.95, 0.9, 0.99]],
        )
        .unwrap();
        let via_colour = crate::pyramid::luminance(&e.apply_rgb(&rgb));
        let via_luminance = e.apply(&crate::pyramid::luminance(&rgb));
        for i in 0..2 {
            let (a, b) = (via_colour.as_slice()[i], via_luminance.as_slice()[i]);
            assert!((a - b).abs() < 1e-6, "pixel {i}: {a} against {b}");
        }
        // A bright pixel is clipped where the camera would have saturated.
        assert_eq!(e.apply_rgb(&rgb).as_slice()[2], [1.0, 1.0, 1.0]);
    }
}
