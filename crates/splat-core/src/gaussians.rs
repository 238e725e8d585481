//! The Gaussian map as structure-of-arrays, storing pre-activation values.

use glam::{Quat, Vec3};

use crate::{Error, Result};

/// Zeroth-order spherical-harmonics constant: colour = 0.5 + `SH_C0` · dc (3DGS convention).
pub const SH_C0: f32 = 0.282_094_8;

/// Tag value meaning "not assigned" for [`GaussianCloud::local_map_ids`] and
/// [`GaussianCloud::object_ids`].
pub const NO_TAG: u32 = u32::MAX;

/// A set of 3D Gaussians (eq. 1), one entry per Gaussian in every array.
///
/// Values are stored before their activation, as optimisers want them:
/// scale = `exp(log_scales)`, opacity = `sigmoid(opacity_logits)`, rotation = the normalised
/// quaternion. All arrays must have the same length ([`GaussianCloud::validate`] checks it at
/// the renderer's boundary).
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GaussianCloud {
    /// Centres μ in the world frame, metres.
    pub means: Vec<Vec3>,
    /// Per-axis log standard deviations (log metres).
    pub log_scales: Vec<Vec3>,
    /// Rotations, glam (x, y, z, w) order; need not be normalised.
    pub rotations: Vec<Quat>,
    /// Opacity logits.
    pub opacity_logits: Vec<f32>,
    /// Degree-0 SH coefficient per channel (RGB).
    pub sh_dc: Vec<Vec3>,
    /// Higher SH coefficients, `[gaussian][coefficient][channel]`, `sh_rest_per_gaussian()` floats
    /// per Gaussian. Empty for degree 0.
    pub sh_rest: Vec<f32>,
    /// Local-map id per Gaussian (background mapping), or [`NO_TAG`].
    pub local_map_ids: Vec<u32>,
    /// Object id per Gaussian (foreground humans/items), or [`NO_TAG`].
    pub object_ids: Vec<u32>,
    sh_degree: u8,
}

/// One Gaussian in activated form, for building clouds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianInit {
    /// Centre in the world frame, metres.
    pub mean: Vec3,
    /// Standard deviations per axis, metres (> 0).
    pub scale: Vec3,
    /// Rotation.
    pub rotation: Quat,
    /// Opacity in (0, 1).
    pub opacity: f32,
    /// Linear RGB colour.
    pub color: Vec3,
}

/// Logistic function.
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Inverse of [`sigmoid`], clamped away from 0 and 1 so the logit stays finite.
pub fn logit(p: f32) -> f32 {
    let p = p.clamp(1e-6, 1.0 - 1e-6);
    (p / (1.0 - p)).ln()
}

/// The degree-0 SH coefficient that renders as `rgb`.
pub fn rgb_to_sh_dc(rgb: Vec3) -> Vec3 {
    (rgb - Vec3::splat(0.5)) / SH_C0
}

impl GaussianCloud {
    /// An empty cloud of SH degree 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty cloud whose Gaussians carry SH coefficients up to `degree` (0–3).
    ///
    /// # Errors
    /// [`Error::Unsupported`] for a degree above 3.
    pub fn with_sh_degree(degree: u8) -> Result<Self> {
        if degree > 3 {
            return Err(Error::Unsupported {
                reason: format!("SH degree {degree} (at most 3)"),
            });
        }
        Ok(Self {
            sh_degree: degree,
            ..Self::default()
        })
    }

    /// Number of Gaussians.
    pub fn len(&self) -> usize {
        self.means.len()
    }

    /// Whether the cloud holds no Gaussian.
    pub fn is_empty(&self) -> bool {
        self.means.is_empty()
    }

    /// SH degree of the colour model.
    pub fn sh_degree(&self) -> u8 {
        self.sh_degree
    }

    /// Floats of `sh_rest` per Gaussian: 3 · ((degree + 1)² − 1).
    pub fn sh_rest_per_gaussian(&self) -> usize {
        let d = self.sh_degree as usize;
        3 * ((d + 1) * (d + 1) - 1)
    }

    /// Appends one Gaussian given in activated form, untagged, with zero higher SH.
    pub fn push(&mut self, g: GaussianInit) {
        self.means.push(g.mean);
        self.log_scales
            .push(Vec3::new(g.scale.x.ln(), g.scale.y.ln(), g.scale.z.ln()));
        self.rotations.push(g.rotation);
        self.opacity_logits.push(logit(g.opacity));
        self.sh_dc.push(rgb_to_sh_dc(g.color));
        let rest = self.sh_rest_per_gaussian();
        self.sh_rest.extend(std::iter::repeat_n(0.0, rest));
        self.local_map_ids.push(NO_TAG);
        self.object_ids.push(NO_TAG);
    }

    /// Appends every Gaussian of `other` (which must have the same SH degree).
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when the SH degrees differ.
    pub fn append(&mut self, other: &GaussianCloud) -> Result<()> {
        if other.sh_degree != self.sh_degree {
            return Err(Error::SizeMismatch {
                what: "SH degree of appended cloud".into(),
                expected: self.sh_degree.to_string(),
                got: other.sh_degree.to_string(),
            });
        }
        self.means.extend_from_slice(&other.means);
        self.log_scales.extend_from_slice(&other.log_scales);
        self.rotations.extend_from_slice(&other.rotations);
        self.opacity_logits.extend_from_slice(&other.opacity_logits);
        self.sh_dc.extend_from_slice(&other.sh_dc);
        self.sh_rest.extend_from_slice(&other.sh_rest);
        self.local_map_ids.extend_from_slice(&other.local_map_ids);
        self.object_ids.extend_from_slice(&other.object_ids);
        Ok(())
    }

    /// Keeps the Gaussians whose `keep` entry is true, in order (pruning).
    ///
    /// # Panics
    /// If `keep.len() != self.len()`.
    pub fn retain(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.len(), "retain mask length");
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&false));
        }
        filter(&mut self.means, keep);
        filter(&mut self.log_scales, keep);
        filter(&mut self.rotations, keep);
        filter(&mut self.opacity_logits, keep);
        filter(&mut self.sh_dc, keep);
        filter(&mut self.local_map_ids, keep);
        filter(&mut self.object_ids, keep);
        let stride = self.sh_rest_per_gaussian();
        if stride > 0 {
            let rest = std::mem::take(&mut self.sh_rest);
            self.sh_rest = rest
                .chunks_exact(stride)
                .zip(keep)
                .filter(|(_, k)| **k)
                .flat_map(|(c, _)| c.iter().copied())
                .collect();
        }
    }

    /// Checks that every array has one entry per Gaussian.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] naming the first array of the wrong length.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        let check = |what: &str, len: usize, want: usize| {
            if len == want {
                Ok(())
            } else {
                Err(Error::SizeMismatch {
                    what: format!("GaussianCloud::{what}"),
                    expected: want.to_string(),
                    got: len.to_string(),
                })
            }
        };
        check("log_scales", self.log_scales.len(), n)?;
        check("rotations", self.rotations.len(), n)?;
        check("opacity_logits", self.opacity_logits.len(), n)?;
        check("sh_dc", self.sh_dc.len(), n)?;
        check(
            "sh_rest",
            self.sh_rest.len(),
            n * self.sh_rest_per_gaussian(),
        )?;
        check("local_map_ids", self.local_map_ids.len(), n)?;
        check("object_ids", self.object_ids.len(), n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn init(x: f32) -> GaussianInit {
        GaussianInit {
            mean: Vec3::new(x, 0.0, 1.0),
            scale: Vec3::splat(0.1),
            rotation: Quat::IDENTITY,
            opacity: 0.7,
            color: Vec3::new(0.2, 0.4, 0.6),
        }
    }

    #[test]
    fn push_stores_pre_activation_values() {
        let mut c = GaussianCloud::new();
        c.push(init(0.0));
        assert!((sigmoid(c.opacity_logits[0]) - 0.7).abs() < 1e-6);
        assert!((c.log_scales[0].x.exp() - 0.1).abs() < 1e-7);
        let rgb = Vec3::splat(0.5) + SH_C0 * c.sh_dc[0];
        assert!((rgb - Vec3::new(0.2, 0.4, 0.6)).length() < 1e-6);
        c.validate().unwrap();
    }

    #[test]
    fn retain_keeps_arrays_aligned() {
        let mut c = GaussianCloud::with_sh_degree(1).unwrap();
        for i in 0..4 {
            c.push(init(i as f32));
        }
        c.sh_rest[9] = 7.0; // Gaussian 1, first float.
        c.retain(&[false, true, false, true]);
        assert_eq!(c.len(), 2);
        assert_eq!(c.means[0].x, 1.0);
        assert_eq!(c.sh_rest[0], 7.0);
        c.validate().unwrap();
    }

    #[test]
    fn validate_names_the_short_array() {
        let mut c = GaussianCloud::new();
        c.push(init(0.0));
        c.opacity_logits.clear();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("opacity_logits"), "{e}");
    }
}
