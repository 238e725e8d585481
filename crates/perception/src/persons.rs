//! Person instances (§IV-A needs their masks and an initial pose): selfie-segmentation
//! probability, thresholded and split into depth-connected components; each component's box
//! is cropped for BlazePose, and only components the landmark model also calls a person
//! (pose presence) are kept — the selfie model, trained on selfies, marks person-like blobs in
//! empty rooms, and this check is what keeps it quiet there.

use std::path::Path;

use splat_core::{DepthImage, Image, Intrinsics, Mask, RgbImage};

use crate::components::{ComponentConfig, depth_components};
use crate::landmarks::{BodyLandmarks, PoseLandmarker, crop_for_box};
use crate::models::{POSE_LANDMARK, SELFIE_SEGMENTATION};
use crate::segment::PersonSegmenter;
use crate::{Class, Error, Instance, Result, bbox};

/// Thresholds of person detection.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PersonConfig {
    /// Pixels with selfie probability at least this are person candidates.
    pub min_probability: f32,
    /// Candidates whose crop BlazePose scores below this are rejected.
    pub min_pose_presence: f32,
    /// With depth: candidates whose box is shorter than this (m, box height × median depth /
    /// fy) are rejected — a body part too small to map as a person.
    pub min_height_m: f32,
    /// With depth: candidates taller than this (m) are rejected (walls, doors).
    pub max_height_m: f32,
    /// How candidate pixels are split and cleaned.
    pub components: ComponentConfig,
}

impl Default for PersonConfig {
    fn default() -> Self {
        Self {
            min_probability: 0.5,
            // Chosen on the tests' frames: people scored ≥ 0.73, false candidates in an
            // empty office mostly < 0.6 (see the closing note of the perception issue).
            min_pose_presence: 0.7,
            min_height_m: 0.5,
            max_height_m: 2.5,
            components: ComponentConfig {
                min_area_fraction: 0.005,
                ..ComponentConfig::default()
            },
        }
    }
}

/// A detected person: mask and landmarks.
#[derive(Clone, Debug, PartialEq)]
pub struct Person {
    /// The mask ([`Class::Person`]; score = mean selfie probability over it).
    pub instance: Instance,
    /// BlazePose on the mask's box.
    pub landmarks: BodyLandmarks,
}

/// Everything one frame's detection saw, for diagnostics.
#[derive(Clone, Debug)]
pub struct Detection {
    /// Accepted persons, largest first.
    pub persons: Vec<Person>,
    /// Candidate components rejected, with why.
    pub rejected: Vec<(Instance, Rejection)>,
    /// The selfie probability map.
    pub probability: Image<f32>,
}

/// Why a candidate was not taken for a person.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rejection {
    /// BlazePose's pose presence on its crop was this, below the threshold.
    PosePresence(f32),
    /// Its metric height (m) was outside the allowed range.
    Height(f32),
}

/// Selfie segmentation + depth components + BlazePose verification.
pub struct PersonDetector {
    segmenter: PersonSegmenter,
    landmarker: PoseLandmarker,
    /// Thresholds.
    pub config: PersonConfig,
}

impl PersonDetector {
    /// Loads both models from `models_dir` on the runtime at `runtime`.
    ///
    /// # Errors
    /// A missing or off-contract model, or a runtime that does not load.
    pub fn load(models_dir: &Path, runtime: &Path, config: PersonConfig) -> Result<Self> {
        Ok(Self {
            segmenter: PersonSegmenter::load(&models_dir.join(SELFIE_SEGMENTATION), runtime)?,
            landmarker: PoseLandmarker::load(&models_dir.join(POSE_LANDMARK), runtime)?,
            config,
        })
    }

    /// Loads from [`crate::models_dir`] on the runtime `ort-env` finds (`ORT_DYLIB_PATH` or
    /// `cargo xtask setup`'s).
    ///
    /// # Errors
    /// As [`Self::load`], or no runtime.
    pub fn load_default(config: PersonConfig) -> Result<Self> {
        let runtime = ort_env::runtime_from_env()?;
        Self::load(&crate::models_dir(), &runtime, config)
    }

    /// The landmark network alone (to track a person's crop from its previous landmarks).
    pub fn landmarker(&self) -> &PoseLandmarker {
        &self.landmarker
    }

    /// Persons in `rgb`; with `depth` (and the intrinsics it goes with) the masks are split
    /// and cleaned by depth and candidates of implausible metric size are rejected.
    ///
    /// # Errors
    /// A depth image or intrinsics of another size, or a model failure.
    pub fn detect(
        &self,
        rgb: &RgbImage,
        depth: Option<(&DepthImage, &Intrinsics)>,
    ) -> Result<Detection> {
        if let Some((d, k)) = depth {
            if d.size() != rgb.size() || (k.width, k.height) != rgb.size() {
                return Err(Error::Input(format!(
                    "depth {:?}, intrinsics {}×{} and colour {:?} differ in size",
                    d.size(),
                    k.width,
                    k.height,
                    rgb.size()
                )));
            }
        }
        let probability = self.segmenter.probability(rgb)?;
        let (w, h) = rgb.size();
        let candidates = Image::from_vec(
            w,
            h,
            probability
                .as_slice()
                .iter()
                .map(|p| *p >= self.config.min_probability)
                .collect(),
        )?;
        let mut persons = Vec::new();
        let mut rejected = Vec::new();
        let depth_image = depth.map(|(d, _)| d);
        for mask in depth_components(&candidates, depth_image, &self.config.components)? {
            let Some(b) = bbox(&mask) else { continue };
            let (sum, n) = mask
                .as_slice()
                .iter()
                .zip(probability.as_slice())
                .filter(|(m, _)| **m)
                .fold((0.0f64, 0usize), |(s, n), (_, p)| {
                    (s + f64::from(*p), n + 1)
                });
            let instance = Instance {
                class: Class::Person,
                mask,
                score: (sum / n.max(1) as f64) as f32,
            };
            if let Some(height) = depth.and_then(|(d, k)| metric_height(&instance.mask, b, d, k)) {
                if !(self.config.min_height_m..=self.config.max_height_m).contains(&height) {
                    rejected.push((instance, Rejection::Height(height)));
                    continue;
                }
            }
            let landmarks = self.landmarker.detect(rgb, crop_for_box(b))?;
            if landmarks.pose_presence >= self.config.min_pose_presence {
                persons.push(Person {
                    instance,
                    landmarks,
                });
            } else {
                rejected.push((instance, Rejection::PosePresence(landmarks.pose_presence)));
            }
        }
        Ok(Detection {
            persons,
            rejected,
            probability,
        })
    }
}

/// Height (m) of a mask's box at the mask's median valid depth; `None` without depth.
fn metric_height(mask: &Mask, b: crate::BBox, depth: &DepthImage, k: &Intrinsics) -> Option<f32> {
    let mut d: Vec<f32> = mask
        .as_slice()
        .iter()
        .zip(depth.as_slice())
        .filter(|(m, z)| **m && **z > 0.0)
        .map(|(_, z)| *z)
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let median = *d.select_nth_unstable_by(mid, f32::total_cmp).1;
    Some((b[3] - b[1] + 1) as f32 * median / k.fy)
}
