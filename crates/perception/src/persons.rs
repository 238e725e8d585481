//! Person instances (§IV-A needs their masks and an initial pose): selfie-segmentation
//! probability, thresholded and split into depth-connected components; each component's box
//! is cropped for BlazePose, and only components the landmark model also calls a person
//! (pose presence) are kept — the selfie model, trained on selfies, marks person-like blobs in
//! empty rooms, and this check is what keeps it quiet there.

use std::path::Path;

use splat_core::{DepthImage, Image, RgbImage};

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
    /// How candidate pixels are split and cleaned.
    pub components: ComponentConfig,
}

impl Default for PersonConfig {
    fn default() -> Self {
        Self {
            min_probability: 0.5,
            min_pose_presence: 0.5,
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
    /// Candidate components BlazePose rejected, with their pose presence.
    pub rejected: Vec<(Instance, f32)>,
    /// The selfie probability map.
    pub probability: Image<f32>,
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

    /// Persons in `rgb` (with `depth`, when given, to split and clean the masks).
    ///
    /// # Errors
    /// A depth image of another size, or a model failure.
    pub fn detect(&self, rgb: &RgbImage, depth: Option<&DepthImage>) -> Result<Detection> {
        if let Some(d) = depth {
            if d.size() != rgb.size() {
                return Err(Error::Input(format!(
                    "depth {:?} and colour {:?} differ in size",
                    d.size(),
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
        for mask in depth_components(&candidates, depth, &self.config.components)? {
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
            let landmarks = self.landmarker.detect(rgb, crop_for_box(b))?;
            if landmarks.pose_presence >= self.config.min_pose_presence {
                persons.push(Person {
                    instance,
                    landmarks,
                });
            } else {
                rejected.push((instance, landmarks.pose_presence));
            }
        }
        Ok(Detection {
            persons,
            rejected,
            probability,
        })
    }
}
