//! SMPL regressors exported to ONNX (ReFit-, HMR-like: person crop → θ, β, camera), run by ONNX
//! Runtime (feature `onnx`).
//!
//! # Contract
//! | tensor | name | type | shape | meaning |
//! |---|---|---|---|---|
//! | input | `crop` | f32 | [1, 3, 224, 224] | the person crop, RGB in [0, 1] (any normalisation is inside the model) |
//! | output | `body_pose` | f32 | [1, 23, 3] | axis-angle of the 23 non-root joints |
//! | output | `global_orient` | f32 | [1, 3] | axis-angle of the root, SMPL frame → camera |
//! | output | `betas` | f32 | [1, B] | shape coefficients (B ≤ the body model's) |
//! | output | `camera` | f32 | [1, 3] | weak perspective (s, t_x, t_y) in crop coordinates, HMR's convention |
//!
//! The up-to-scale root translation of the paper is t_root = (t_x, t_y, 2 f / (224 s)) for a crop
//! seen with focal length f (pixels); [`crate::scale::real_scale`] then fixes its scale.

use std::path::Path;
use std::sync::Mutex;

use glam::DVec3;
use ort_env::ort::session::Session;
use ort_env::ort::value::Tensor;
use splat_core::RgbImage;

use crate::{BodyPose, Error, Result};

/// Crop edge the contract fixes.
pub const CROP: u32 = 224;

/// What a regressor returns for one crop.
#[derive(Clone, Debug, PartialEq)]
pub struct Regression {
    /// θ, β and the root rotation (translation zero: see [`Regression::root_translation`]).
    pub pose: BodyPose,
    /// Weak-perspective camera (s, t_x, t_y).
    pub camera: [f64; 3],
}

impl Regression {
    /// The up-to-scale root translation for a crop seen with focal length `focal_px`.
    ///
    /// # Errors
    /// A non-positive scale s.
    pub fn root_translation(&self, focal_px: f64) -> Result<DVec3> {
        let [s, tx, ty] = self.camera;
        if !(s > 0.0) {
            return Err(Error::Invalid(format!("weak-perspective scale {s}")));
        }
        Ok(DVec3::new(tx, ty, 2.0 * focal_px / (f64::from(CROP) * s)))
    }
}

/// A regressor behind the contract above.
pub struct SmplRegressor {
    session: Mutex<Session>,
    model: std::path::PathBuf,
}

const OUTPUTS: [&str; 4] = ["body_pose", "global_orient", "betas", "camera"];

impl SmplRegressor {
    /// Loads `model` with the ONNX Runtime library at `runtime` and checks the tensor names.
    ///
    /// # Errors
    /// A missing model or runtime, or a model off the contract, naming the file.
    pub fn load(model: &Path, runtime: &Path) -> Result<Self> {
        let session = ort_env::load_session(model, runtime, &["crop"], &OUTPUTS)?;
        Ok(Self {
            session: Mutex::new(session),
            model: model.to_path_buf(),
        })
    }

    /// Regresses the body from a 224 × 224 crop.
    ///
    /// # Errors
    /// A crop of another size, a runtime failure, or outputs of the wrong shape or non-finite.
    pub fn regress(&self, crop: &RgbImage) -> Result<Regression> {
        let bad = |m: String| Error::Invalid(format!("{}: {m}", self.model.display()));
        if crop.size() != (CROP, CROP) {
            return Err(bad(format!(
                "crop is {:?}, the contract needs 224×224",
                crop.size()
            )));
        }
        let n = (CROP * CROP) as usize;
        let mut data = vec![0.0f32; 3 * n];
        for (i, p) in crop.as_slice().iter().enumerate() {
            for c in 0..3 {
                data[c * n + i] = p[c];
            }
        }
        let input = Tensor::from_array(([1usize, 3, CROP as usize, CROP as usize], data))
            .map_err(|e| bad(e.to_string()))?;
        let mut session = self
            .session
            .lock()
            .map_err(|_| bad("session poisoned by an earlier panic".into()))?;
        let out = session
            .run(ort_env::ort::inputs!["crop" => input])
            .map_err(|e| bad(e.to_string()))?;
        let get = |name: &str, dims: &[i64]| -> Result<Vec<f64>> {
            let (shape, v) = out[name]
                .try_extract_tensor::<f32>()
                .map_err(|e| bad(format!("{name}: {e}")))?;
            let have: Vec<i64> = shape.iter().copied().collect();
            let fits =
                have.len() == dims.len() && have.iter().zip(dims).all(|(h, d)| *d < 0 || h == d);
            if !fits || v.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!(
                    "{name} has shape {have:?} (expected {dims:?}) or non-finite values"
                )));
            }
            Ok(v.iter().map(|x| f64::from(*x)).collect())
        };
        let body = get("body_pose", &[1, 23, 3])?;
        let root = get("global_orient", &[1, 3])?;
        let betas = get("betas", &[1, -1])?;
        let cam = get("camera", &[1, 3])?;
        Ok(Regression {
            pose: BodyPose {
                betas,
                body_pose: body
                    .chunks(3)
                    .map(|c| DVec3::new(c[0], c[1], c[2]))
                    .collect(),
                global_orient: DVec3::new(root[0], root[1], root[2]),
                transl: DVec3::ZERO,
            },
            camera: [cam[0], cam[1], cam[2]],
        })
    }
}
