//! Flow networks exported to ONNX (RAFT and anything with the same contract), run by ONNX
//! Runtime loaded at run time (`ort` with `load-dynamic`).
//!
//! # Contract
//! | tensor | name | type | shape | meaning |
//! |---|---|---|---|---|
//! | input | `image1` | f32 | [1, 3, H, W] | first image, RGB, 0–255 |
//! | input | `image2` | f32 | [1, 3, H, W] | second image, same layout |
//! | output | `flow` | f32 | [1, 2, H, W] | (u, v) in pixels from image1 to image2 |
//!
//! H and W are multiples of 8 (RAFT's feature stride): images are padded by edge
//! replication to the next multiple, split evenly between the sides as RAFT's own
//! `InputPadder` does, and the flow is cropped back. `models/export_raft.py` exports
//! torchvision's RAFT in this form; `models/make_tiny_flow_onnx.py` writes the tiny models the
//! tests use.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ndarray::Array4;
use ort_env::ort::session::Session;
use ort_env::ort::value::Tensor;
use splat_core::RgbImage;

use crate::{Error, FlowField, OpticalFlow, Result};

/// A flow network behind the ONNX contract above.
pub struct OnnxFlow {
    // `Session::run` needs `&mut`; the trait hands out `&self`.
    session: Mutex<Session>,
    model: PathBuf,
}

fn model_error(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::Model(format!("{}: {what}", path.display()))
}

impl OnnxFlow {
    /// Loads `model` with the ONNX Runtime library at `runtime` (e.g. the
    /// `libonnxruntime.so.1.31.1` of the `onnxruntime` PyPI wheel) and checks the contract.
    ///
    /// # Errors
    /// A runtime that cannot be loaded or is too old, a missing or invalid model, or a model
    /// whose inputs and outputs are not the contract's — each naming the file.
    pub fn load(model: &Path, runtime: &Path) -> Result<Self> {
        let session = ort_env::load_session(model, runtime, &["image1", "image2"], &["flow"])?;
        Ok(Self {
            session: Mutex::new(session),
            model: model.to_path_buf(),
        })
    }

    /// [`OnnxFlow::load`] with the runtime named by `ORT_DYLIB_PATH`.
    ///
    /// # Errors
    /// As [`OnnxFlow::load`], or when the variable is unset.
    pub fn load_with_env_runtime(model: &Path) -> Result<Self> {
        let runtime = ort_env::runtime_from_env()?;
        Self::load(model, &runtime)
    }
}

/// Padding of one dimension to a multiple of 8: (before, padded length).
fn pad8(n: usize) -> (usize, usize) {
    let padded = n.div_ceil(8) * 8;
    ((padded - n) / 2, padded)
}

/// The image as a [1, 3, H', W'] tensor in 0–255 with edge-replicated padding.
fn tensor(img: &RgbImage, (top, hp): (usize, usize), (left, wp): (usize, usize)) -> Array4<f32> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    Array4::from_shape_fn((1, 3, hp, wp), |(_, c, y, x)| {
        let sy = y.saturating_sub(top).min(h - 1);
        let sx = x.saturating_sub(left).min(w - 1);
        255.0 * img.as_slice()[sy * w + sx][c]
    })
}

impl OpticalFlow for OnnxFlow {
    fn flow(&self, a: &RgbImage, b: &RgbImage) -> Result<FlowField> {
        crate::same_size(a, b)?;
        let (w, h) = (a.width() as usize, a.height() as usize);
        let (py, px) = (pad8(h), pad8(w));
        let to_value = |img: &RgbImage| {
            Tensor::from_array(tensor(img, py, px)).map_err(|e| model_error(&self.model, e))
        };
        let (t1, t2) = (to_value(a)?, to_value(b)?);
        let mut session = self
            .session
            .lock()
            .map_err(|_| model_error(&self.model, "session poisoned by an earlier panic"))?;
        let outputs = session
            .run(ort_env::ort::inputs!["image1" => t1, "image2" => t2])
            .map_err(|e| model_error(&self.model, e))?;
        let (shape, data) = outputs["flow"]
            .try_extract_tensor::<f32>()
            .map_err(|e| model_error(&self.model, e))?;
        let dims: Vec<i64> = shape.iter().copied().collect();
        let expected = [1, 2, py.1 as i64, px.1 as i64];
        if dims != expected {
            return Err(model_error(
                &self.model,
                format!("output \"flow\" has shape {dims:?}, expected {expected:?}"),
            ));
        }
        let (hp, wp) = (py.1, px.1);
        let uv = (0..h * w)
            .map(|i| {
                let (y, x) = (i / w + py.0, i % w + px.0);
                [data[y * wp + x], data[hp * wp + y * wp + x]]
            })
            .collect();
        let mut field = FlowField::from_uv(w as u32, h as u32, uv)?;
        // A network can emit NaN on degenerate input; such pixels are not to be used.
        let bad: Vec<bool> = field
            .uv()
            .iter()
            .map(|[u, v]| !(u.is_finite() && v.is_finite()))
            .collect();
        for (c, bad) in field.confidences_mut().iter_mut().zip(bad) {
            if bad {
                *c = 0.0;
            }
        }
        Ok(field)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padding_reaches_a_multiple_of_eight_split_evenly() {
        assert_eq!(pad8(480), (0, 480));
        assert_eq!(pad8(436), (2, 440));
        assert_eq!(pad8(21), (1, 24));
    }
}
