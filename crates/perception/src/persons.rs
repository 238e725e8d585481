//! Person instances (§IV-A needs their masks and an initial pose). A person *detector* decides
//! where people are: MoveNet MultiPose gives boxes, scores and keypoints over the whole frame.
//! Inside each box the mask is the depth region at the person's depth, filled by the selfie
//! model where depth has holes ([`box_mask`]); BlazePose can add 33 landmarks on the box for the
//! body-model fit. Selfie segmentation alone is not used to find people: trained on selfies, it
//! marks person-like blobs in empty rooms and misses people seen from behind.

use std::path::Path;

use splat_core::{DepthImage, Image, Intrinsics, Mask, RgbImage};

use crate::box_mask::{BoxMaskConfig, box_mask};
use crate::centernet::{self, CenterNet, box_iou};
use crate::landmarks::{BodyLandmarks, PoseLandmarker, crop_for_box};
use crate::models::{CENTERNET, MULTIPOSE, POSE_LANDMARK, SELFIE_SEGMENTATION};
use crate::multipose::{KEYPOINTS, MultiPose, PoseBox};
use crate::segment::PersonSegmenter;
use crate::{Class, Error, Instance, Result, area, bbox};

/// Thresholds and options of person detection.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PersonConfig {
    /// MoveNet boxes scoring at least this are people. Chosen on data: on the person-free
    /// fr1_rpy frames the highest score was 0.43 (a chair and desk); people on Bonn `crowd`
    /// scored 0.41–0.77, most above 0.45 (the frames a person is missed are left to the
    /// geometric check).
    pub min_score: f32,
    /// With depth, a box scoring from this up to `min_score` is a person too when its mask is
    /// at least `low_score_min_height_m` tall: MoveNet scores people seen from behind or cut
    /// by the border low (0.2–0.45 on Bonn `crowd`), while the furniture it takes for people
    /// (fr1_rpy: up to 0.46) stands under 0.8 m. Set it to `min_score` or above to turn
    /// this off; without depth it is off.
    pub low_score: f32,
    /// The metric height (m) a box scoring below `min_score` needs (see `low_score`).
    pub low_score_min_height_m: f32,
    /// With depth: masks whose box is shorter than this (m, box height × median depth / fy)
    /// are rejected; 0 keeps every size (people cut by the border are short).
    pub min_height_m: f32,
    /// With depth: masks taller than this (m) are rejected (walls, doors).
    pub max_height_m: f32,
    /// Masks smaller than this fraction of the frame are dropped.
    pub min_area_fraction: f32,
    /// Refine the masks with selfie segmentation (fills depth holes at hair and edges).
    pub selfie: bool,
    /// Run BlazePose on each person's box for 33 landmarks (needed to fit the body model).
    pub landmarks: bool,
    /// Also run the COCO detector CenterNet and take its people that MoveNet did not find
    /// (no accepted MoveNet box overlaps theirs by [`Self::centernet_overlap`] IoU or more):
    /// on the Bonn `crowd` slice MoveNet misses people CenterNet finds (docs/tuning.md).
    pub centernet: bool,
    /// CenterNet people scoring at least this are candidates (their masks still pass the
    /// metric-size and area checks). Chosen on data: people on Bonn `crowd` scored 0.5–0.75,
    /// false boxes at most 0.33 (`../shared/notes/toolchain.md`).
    pub centernet_min_score: f32,
    /// A CenterNet box overlapping an accepted MoveNet box by at least this IoU is that person.
    pub centernet_overlap: f32,
    /// CenterNet's input: the frame's longer side scaled to this many pixels (a multiple of
    /// [`centernet::STRIDE`]). Its time grows with the input's area. 320 is the long side of
    /// `pgslam`'s half-resolution frames: on the Bonn slice it finds the people 512 finds
    /// (and two more) in 11 ms instead of 26 (docs/tuning.md).
    pub centernet_long_side: u32,
    /// How a box becomes a mask.
    pub masks: BoxMaskConfig,
}

impl Default for PersonConfig {
    fn default() -> Self {
        Self {
            min_score: 0.45,
            low_score: 0.2,
            low_score_min_height_m: 1.0,
            min_height_m: 0.0,
            max_height_m: 2.5,
            min_area_fraction: 0.002,
            selfie: true,
            landmarks: true,
            centernet: true,
            centernet_min_score: 0.4,
            centernet_overlap: 0.3,
            centernet_long_side: 320,
            masks: BoxMaskConfig::default(),
        }
    }
}

impl PersonConfig {
    /// Why a candidate of `score` (at least the lower of `min_score` and `low_score`) whose
    /// mask is `height` m tall (`None`: no depth) is not a person; `None` if it is one.
    fn rejection(&self, score: f32, height: Option<f32>) -> Option<Rejection> {
        match height {
            Some(h) if !(self.min_height_m..=self.max_height_m).contains(&h) => {
                Some(Rejection::Height(h))
            }
            _ if score >= self.min_score => None,
            Some(h) if score >= self.low_score && h >= self.low_score_min_height_m => None,
            _ => Some(Rejection::Score(score)),
        }
    }
}

/// A detected person.
#[derive(Clone, Debug, PartialEq)]
pub struct Person {
    /// The mask ([`Class::Person`]; score = the detector's).
    pub instance: Instance,
    /// The detector's box and 17 keypoints.
    pub detection: PoseBox,
    /// BlazePose on the box, when [`PersonConfig::landmarks`] is on.
    pub landmarks: Option<BodyLandmarks>,
}

/// Everything one frame's detection saw, for diagnostics.
#[derive(Clone, Debug)]
pub struct Detection {
    /// Accepted persons, highest score first.
    pub persons: Vec<Person>,
    /// The detector's other candidates, with why they were not taken.
    pub rejected: Vec<(PoseBox, Rejection)>,
    /// The selfie probability map, when [`PersonConfig::selfie`] is on.
    pub probability: Option<Image<f32>>,
}

/// Why a detector candidate was not taken for a person.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rejection {
    /// Its score was this, below [`PersonConfig::min_score`].
    Score(f32),
    /// Its mask's metric height (m) was outside the allowed range.
    Height(f32),
    /// Its mask was smaller than [`PersonConfig::min_area_fraction`].
    Area(usize),
}

/// MoveNet MultiPose (and, optionally, CenterNet) boxes + depth/selfie masks + (optionally)
/// BlazePose landmarks.
pub struct PersonDetector {
    detector: MultiPose,
    coco: Option<CenterNet>,
    segmenter: PersonSegmenter,
    landmarker: PoseLandmarker,
    /// Thresholds.
    pub config: PersonConfig,
}

impl PersonDetector {
    /// Loads the models from the models root `models_dir` (see [`crate::models_dir`]) on the
    /// runtime at `runtime`: MoveNet, selfie segmentation, BlazePose, and CenterNet when
    /// [`PersonConfig::centernet`] is on.
    ///
    /// # Errors
    /// A missing or off-contract model, or a runtime that does not load.
    pub fn load(models_dir: &Path, runtime: &Path, config: PersonConfig) -> Result<Self> {
        Ok(Self {
            detector: MultiPose::load(&models_dir.join(MULTIPOSE), runtime)?,
            coco: if config.centernet {
                Some(CenterNet::load(
                    &models_dir.join(CENTERNET),
                    runtime,
                    config.centernet_long_side,
                )?)
            } else {
                None
            },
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

    /// Persons in `rgb`; with `depth` (and the intrinsics it goes with) each mask is the
    /// person's depth region and masks of implausible metric size are rejected.
    ///
    /// # Errors
    /// A depth image or intrinsics of another size, or a model failure.
    pub fn detect(
        &self,
        rgb: &RgbImage,
        depth: Option<(&DepthImage, &Intrinsics)>,
    ) -> Result<Detection> {
        let (w, h) = rgb.size();
        if let Some((d, k)) = depth {
            if d.size() != (w, h) || (k.width, k.height) != (w, h) {
                return Err(Error::Input(format!(
                    "depth {:?}, intrinsics {}×{} and colour {:?} differ in size",
                    d.size(),
                    k.width,
                    k.height,
                    (w, h)
                )));
            }
        }
        let cfg = &self.config;
        // Without depth a low score cannot be vouched for by the mask's size.
        let lowest = match depth {
            Some(_) => cfg.min_score.min(cfg.low_score),
            None => cfg.min_score,
        };
        let (candidates, mut rejected): (Vec<PoseBox>, Vec<PoseBox>) = self
            .detector
            .detect(rgb)?
            .into_iter()
            .partition(|p| p.score >= lowest);
        let mut rejected: Vec<(PoseBox, Rejection)> = rejected
            .drain(..)
            .map(|p| (p, Rejection::Score(p.score)))
            .collect();
        let coco = self.coco_people(rgb)?;
        let probability = if cfg.selfie && !(candidates.is_empty() && coco.is_empty()) {
            Some(self.segmenter.probability(rgb)?)
        } else {
            None
        };
        let min_area = (cfg.min_area_fraction * (w * h) as f32).ceil() as usize;
        let mut persons: Vec<Person> = Vec::new();
        // MoveNet's candidates first: their keypoints seed the masks; then CenterNet's people
        // that none of MoveNet's accepted boxes overlaps.
        let queue =
            (candidates.into_iter().map(|c| (c, false))).chain(coco.into_iter().map(|c| (c, true)));
        for (candidate, from_coco) in queue {
            if from_coco
                && persons
                    .iter()
                    .any(|p| box_iou(p.detection.bbox, candidate.bbox) >= cfg.centernet_overlap)
            {
                continue;
            }
            let depth_image = depth.map(|(d, _)| d);
            let mask = box_mask(
                &candidate,
                w,
                h,
                depth_image,
                probability.as_ref(),
                &cfg.masks,
            )?;
            let n = area(&mask);
            if n < min_area.max(1) {
                rejected.push((candidate, Rejection::Area(n)));
                continue;
            }
            let b = bbox(&mask).expect("non-empty mask");
            let height = depth.and_then(|(d, k)| metric_height(&mask, b, d, k));
            let why = if from_coco {
                // Its score passed CenterNet's threshold already; the metric size binds.
                cfg.rejection(1.0, height)
            } else {
                cfg.rejection(candidate.score, height)
            };
            if let Some(why) = why {
                rejected.push((candidate, why));
                continue;
            }
            let landmarks = if cfg.landmarks {
                Some(self.landmarker.detect(rgb, crop_for_box(b))?)
            } else {
                None
            };
            persons.push(Person {
                instance: Instance {
                    class: Class::Person,
                    mask,
                    score: candidate.score,
                },
                detection: candidate,
                landmarks,
            });
        }
        Ok(Detection {
            persons,
            rejected,
            probability,
        })
    }

    /// CenterNet's people scoring at least [`PersonConfig::centernet_min_score`], as boxes
    /// without keypoints; empty when CenterNet is off.
    fn coco_people(&self, rgb: &RgbImage) -> Result<Vec<PoseBox>> {
        let Some(net) = &self.coco else {
            return Ok(Vec::new());
        };
        Ok(net
            .detect(rgb)?
            .into_iter()
            .filter(|b| b.class == centernet::PERSON && b.score >= self.config.centernet_min_score)
            .map(|b| PoseBox {
                bbox: b.bbox,
                score: b.score,
                keypoints: [[0.0; 3]; KEYPOINTS],
            })
            .collect())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_low_score_needs_a_person_sized_mask() {
        let cfg = PersonConfig::default();
        // A confident box is a person with or without depth.
        assert_eq!(cfg.rejection(0.6, None), None);
        assert_eq!(cfg.rejection(0.6, Some(0.7)), None);
        // A low one only when its mask is over a metre tall (a person cut by the border).
        assert_eq!(cfg.rejection(0.3, Some(1.2)), None);
        assert_eq!(cfg.rejection(0.3, Some(0.7)), Some(Rejection::Score(0.3)));
        assert_eq!(cfg.rejection(0.3, None), Some(Rejection::Score(0.3)));
        // The metric range binds every score.
        assert_eq!(cfg.rejection(0.9, Some(3.0)), Some(Rejection::Height(3.0)));
        // low_score at min_score turns the rule off.
        let off = PersonConfig {
            low_score: cfg.min_score,
            ..cfg
        };
        assert_eq!(off.rejection(0.3, Some(1.2)), Some(Rejection::Score(0.3)));
    }
}
