//! One loaded network with the contract pgslam's converted models share: a single NHWC input
//! `image` (MediaPipe: [1, 256, 256, 3] float RGB in [0, 1]; MoveNet: int32 RGB 0–255;
//! CenterNet: float RGB 0–255 of a free size) and named float outputs of fixed shapes
//! (`models/*/README.md`).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ndarray::Array4;
use ort_env::ort::session::Session;
use ort_env::ort::value::{PrimitiveTensorElementType, Tensor, ValueType};

use crate::{Error, Result};

/// Input side of both MediaPipe models (selfie segmentation, BlazePose landmarks).
pub(crate) const INPUT: usize = 256;
/// Their input's dimensions.
pub(crate) const SQUARE_INPUT: [i64; 4] = [1, INPUT as i64, INPUT as i64, 3];

pub(crate) struct Network {
    path: PathBuf,
    session: Mutex<Session>,
}

fn contract(path: &Path, reason: impl std::fmt::Display) -> Error {
    Error::Contract {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

impl Network {
    /// Loads `model` on the ONNX Runtime at `runtime`, checking its tensor names and that its
    /// input has the dimensions `input` (-1: a free one).
    pub fn load(model: &Path, runtime: &Path, input: &[i64], outputs: &[&str]) -> Result<Self> {
        let session = ort_env::load_session(model, runtime, &["image"], outputs)?;
        let have: Option<Vec<i64>> = match session.inputs()[0].dtype() {
            ValueType::Tensor { shape, .. } => Some(shape.iter().copied().collect()),
            _ => None,
        };
        if have.as_deref() != Some(input) {
            return Err(contract(
                model,
                format!("input \"image\" has dimensions {have:?}, expected {input:?} (-1: free)"),
            ));
        }
        Ok(Self {
            path: model.to_path_buf(),
            session: Mutex::new(session),
        })
    }

    /// Runs on `input` and returns each output in `outputs` (name, expected shape), flat.
    pub fn run<T>(&self, input: Array4<T>, outputs: &[(&str, &[i64])]) -> Result<Vec<Vec<f32>>>
    where
        T: PrimitiveTensorElementType + Clone + std::fmt::Debug + 'static,
    {
        let t = Tensor::from_array(input).map_err(|e| contract(&self.path, e))?;
        let mut session = self
            .session
            .lock()
            .map_err(|_| contract(&self.path, "session poisoned by an earlier panic"))?;
        let out = session
            .run(ort_env::ort::inputs!["image" => t])
            .map_err(|e| contract(&self.path, e))?;
        outputs
            .iter()
            .map(|(name, shape)| {
                let (s, data) = out[*name]
                    .try_extract_tensor::<f32>()
                    .map_err(|e| contract(&self.path, e))?;
                let dims: Vec<i64> = s.iter().copied().collect();
                if dims != *shape {
                    return Err(contract(
                        &self.path,
                        format!("output \"{name}\" has shape {dims:?}, expected {shape:?}"),
                    ));
                }
                if let Some(bad) = data.iter().position(|v| !v.is_finite()) {
                    return Err(contract(
                        &self.path,
                        format!("output \"{name}\" has a non-finite value at {bad}"),
                    ));
                }
                Ok(data.to_vec())
            })
            .collect()
    }
}
