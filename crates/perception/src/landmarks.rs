//! BlazePose body landmarks (MediaPipe Pose, full model) on a square person crop: 39
//! landmarks — the 33 documented body points, then 6 auxiliary ones — each with image
//! position, relative depth, visibility and presence, plus 39 world landmarks in metres
//! (hip-centred, y down) and the crop's pose-presence score. The BlazePose detector does not
//! convert to ONNX, so the crop comes from a person mask's box or from the previous frame's
//! landmarks.

use std::path::Path;

use crate::crop::Crop;
use crate::network::{INPUT, Network, SQUARE_INPUT};
use crate::{BBox, Result};
use splat_core::RgbImage;

/// Landmarks per pose (33 body + 6 auxiliary; see [`ALIGNMENT`]).
pub const LANDMARKS: usize = 39;
/// Indices of the left and right hip among the body landmarks.
pub const HIPS: [usize; 2] = [23, 24];
/// Body landmarks (the documented BlazePose topology).
pub const BODY_LANDMARKS: usize = 33;
/// Crop side over the person box's longer side (MediaPipe's ROI scale is 1.25).
pub const CROP_SCALE: f32 = 1.25;

/// One pose.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BodyLandmarks {
    /// Pixel positions in the frame (pixel-centre convention: pixel (x, y) is at (x, y)).
    pub image: Vec<[f32; 2]>,
    /// Depth relative to the hips, in frame pixels (the scale of x; smaller = nearer).
    pub z: Vec<f32>,
    /// Probability that the landmark is visible (not occluded), in [0, 1].
    pub visibility: Vec<f32>,
    /// Probability that the landmark is inside the crop, in [0, 1].
    pub presence: Vec<f32>,
    /// World landmarks: metres, origin at the hip centre, y down (BlazePose's frame).
    pub world: Vec<[f32; 3]>,
    /// Probability that the crop holds a person at all, in [0, 1].
    pub pose_presence: f32,
    /// The crop the landmarks were found in.
    pub crop: CropWindow,
}

/// The square crop (frame pixels) a pose was estimated in.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CropWindow {
    /// Centre x (continuous coordinates).
    pub cx: f32,
    /// Centre y.
    pub cy: f32,
    /// Side.
    pub side: f32,
}

impl BodyLandmarks {
    /// The root (hip-centre) position in the frame: the midpoint of the hips, the 2D point of
    /// the paper's real-scale rule.
    pub fn root_2d(&self) -> [f32; 2] {
        let [l, r] = HIPS.map(|i| self.image[i]);
        [0.5 * (l[0] + r[0]), 0.5 * (l[1] + r[1])]
    }

    /// The box around the body landmarks present with probability ≥ `min_presence`, `None`
    /// when fewer than 4 are.
    pub fn bbox(&self, width: u32, height: u32, min_presence: f32) -> Option<BBox> {
        let pts: Vec<[f32; 2]> = (0..BODY_LANDMARKS)
            .filter(|&i| self.presence[i] >= min_presence)
            .map(|i| self.image[i])
            .collect();
        if pts.len() < 4 {
            return None;
        }
        let clamp = |v: f32, hi: u32| v.round().clamp(0.0, (hi - 1) as f32) as u32;
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for [x, y] in pts {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        Some([
            clamp(x0, width),
            clamp(y0, height),
            clamp(x1, width),
            clamp(y1, height),
        ])
    }
}

/// The BlazePose landmark network.
pub struct PoseLandmarker {
    net: Network,
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl PoseLandmarker {
    /// Loads the model (`models/mediapipe/pose_landmark_full.onnx`) on the runtime at
    /// `runtime`.
    ///
    /// # Errors
    /// A missing or off-contract model, or a runtime that does not load.
    pub fn load(model: &Path, runtime: &Path) -> Result<Self> {
        Ok(Self {
            net: Network::load(
                model,
                runtime,
                &SQUARE_INPUT,
                &["landmarks", "presence", "world_landmarks"],
            )?,
        })
    }

    /// Landmarks of the person in the square `crop` of `rgb` (see [`crop_for_box`] and
    /// [`crop_for_landmarks`]).
    ///
    /// # Errors
    /// A runtime failure or an output off the contract.
    pub fn detect(&self, rgb: &RgbImage, crop: CropWindow) -> Result<BodyLandmarks> {
        let c = Crop {
            cx: crop.cx,
            cy: crop.cy,
            side: crop.side,
        };
        let out = self.net.run(
            c.tensor(rgb, INPUT),
            &[
                ("landmarks", &[1, 5 * LANDMARKS as i64]),
                ("presence", &[1, 1]),
                ("world_landmarks", &[1, 3 * LANDMARKS as i64]),
            ],
        )?;
        let (lm, presence, world) = (&out[0], out[1][0], &out[2]);
        let k = c.side / INPUT as f32;
        Ok(BodyLandmarks {
            image: (0..LANDMARKS)
                .map(|i| {
                    let (x, y) = c.to_image(INPUT, lm[5 * i], lm[5 * i + 1]);
                    [x - 0.5, y - 0.5]
                })
                .collect(),
            z: (0..LANDMARKS).map(|i| lm[5 * i + 2] * k).collect(),
            // The model emits visibility and presence as logits.
            visibility: (0..LANDMARKS).map(|i| sigmoid(lm[5 * i + 3])).collect(),
            presence: (0..LANDMARKS).map(|i| sigmoid(lm[5 * i + 4])).collect(),
            world: (0..LANDMARKS)
                .map(|i| [world[3 * i], world[3 * i + 1], world[3 * i + 2]])
                .collect(),
            pose_presence: presence,
            crop,
        })
    }
}

/// The crop for a person box (e.g. a mask's): [`CROP_SCALE`] times its longer side.
pub fn crop_for_box(bbox: BBox) -> CropWindow {
    let c = Crop::around(bbox, CROP_SCALE);
    CropWindow {
        cx: c.cx,
        cy: c.cy,
        side: c.side,
    }
}

/// Auxiliary landmarks MediaPipe derives its next region of interest from: the body centre
/// and a point beyond the head, half the body's extent away.
pub const ALIGNMENT: [usize; 2] = [33, 34];

/// The crop for the next frame from this frame's landmarks, as MediaPipe tracks a pose:
/// centred on the body-centre landmark, with side 1.25 × twice its distance to the alignment
/// point (upright here: the crop is not rotated). Falls back to the box around the present
/// body landmarks; `None` when neither is available.
pub fn crop_for_landmarks(lm: &BodyLandmarks, width: u32, height: u32) -> Option<CropWindow> {
    let [c, a] = ALIGNMENT;
    let reach = (lm.image[a][0] - lm.image[c][0]).hypot(lm.image[a][1] - lm.image[c][1]);
    if lm.presence[c] >= 0.5 && reach > 1.0 {
        // Back to continuous coordinates (landmarks are at pixel centres).
        return Some(CropWindow {
            cx: lm.image[c][0] + 0.5,
            cy: lm.image[c][1] + 0.5,
            side: CROP_SCALE * 2.0 * reach,
        });
    }
    lm.bbox(width, height, 0.5).map(crop_for_box)
}
