//! Sensor blackouts and relocalisation (TOML section `[recovery]`).
//!
//! A frame with (nearly) no valid depth cannot be localised by stage 1, which back-projects
//! observed depth: it gets no pose and leaves the map alone. A frame with depth but no image
//! content (a covered lens, a dropped colour stream) is localised on depth alone and not
//! mapped, so no black Gaussians enter the background. After a blackout, or when stage 1
//! fails, the camera is relocalised against the map from the last pose and the latest
//! keyframes' poses, rather than from a constant-velocity guess that the gap made stale.

use splat_core::Frame;

/// Blackout detection and relocalisation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecoveryConfig {
    /// A frame with valid depth on fewer than this fraction of its pixels is a depth blackout.
    pub min_depth_fraction: f64,
    /// A frame whose luminance (in [0, 1]) has a standard deviation below this has no image
    /// content. 0.005 is about one grey level of 8-bit colour: real frames, dark ones included,
    /// lie far above it.
    pub min_intensity_std: f64,
    /// Relocalisation tries the last pose and this many of the latest keyframes' poses
    /// (0: no relocalisation; tracking then resumes from the constant-velocity prediction).
    pub relocalize_keyframes: usize,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        Self {
            min_depth_fraction: 0.05,
            min_intensity_std: 0.005,
            relocalize_keyframes: 10,
        }
    }
}

/// What a blacked-out frame lacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Blackout {
    /// (Nearly) no valid depth: no pose, not mapped.
    NoDepth,
    /// Depth but no image content: localised on depth alone, not mapped.
    NoImage,
}

impl std::fmt::Display for Blackout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::NoDepth => "no valid depth",
            Self::NoImage => "no image content",
        })
    }
}

impl RecoveryConfig {
    /// Whether `frame` is blacked out, and how.
    pub fn assess(&self, frame: &Frame) -> Option<Blackout> {
        let depth = frame.depth.as_slice();
        let valid = depth.iter().filter(|&&d| d > 0.0 && d.is_finite()).count();
        if (valid as f64) < self.min_depth_fraction * depth.len() as f64 {
            return Some(Blackout::NoDepth);
        }
        let luminance: Vec<f64> = frame
            .rgb
            .as_slice()
            .iter()
            .map(|c| f64::from(0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]))
            .collect();
        let n = luminance.len().max(1) as f64;
        let mean = luminance.iter().sum::<f64>() / n;
        let var = luminance.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n;
        (var.sqrt() < self.min_intensity_std).then_some(Blackout::NoImage)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_core::{Image, Intrinsics};

    fn frame(rgb: [f32; 3], depth: f32, textured: bool) -> Frame {
        let (w, h) = (32, 24);
        let k = Intrinsics::try_new(30.0, 30.0, 16.0, 12.0, w, h).unwrap();
        let rgb = Image::from_vec(
            w,
            h,
            (0..w * h)
                .map(|i| {
                    let t = if textured { (i % 7) as f32 / 7.0 } else { 0.0 };
                    [rgb[0] + t * 0.5, rgb[1], rgb[2]]
                })
                .collect(),
        )
        .unwrap();
        let depth = Image::new(w, h, depth);
        Frame::try_new(0.0, rgb, depth, k).unwrap()
    }

    #[test]
    fn blackouts_are_told_apart_from_dark_but_real_frames() {
        let cfg = RecoveryConfig::default();
        assert_eq!(
            cfg.assess(&frame([0.1; 3], 0.0, true)),
            Some(Blackout::NoDepth)
        );
        assert_eq!(
            cfg.assess(&frame([0.0; 3], 1.5, false)),
            Some(Blackout::NoImage)
        );
        assert_eq!(
            cfg.assess(&frame([0.5; 3], 1.5, false)),
            Some(Blackout::NoImage)
        );
        // A dark frame with a little texture (a few grey levels) is a real frame.
        assert_eq!(cfg.assess(&frame([0.02; 3], 1.5, true)), None);
    }
}
