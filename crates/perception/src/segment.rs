//! Person probability from MediaPipe selfie segmentation: the frame letterboxed into the
//! network's 256² input (aspect kept, black bars), the 256² probability map sampled back at
//! every pixel.

use std::path::Path;

use splat_core::{Image, RgbImage};

use crate::Result;
use crate::crop::Crop;
use crate::network::{INPUT, Network, SQUARE_INPUT};

/// The selfie segmentation network.
pub struct PersonSegmenter {
    net: Network,
}

impl PersonSegmenter {
    /// Loads the model (`models/mediapipe/selfie_segmentation.onnx`) on the runtime at
    /// `runtime`.
    ///
    /// # Errors
    /// A missing or off-contract model, or a runtime that does not load.
    pub fn load(model: &Path, runtime: &Path) -> Result<Self> {
        Ok(Self {
            net: Network::load(model, runtime, &SQUARE_INPUT, &["person"])?,
        })
    }

    /// Person probability per pixel of `rgb`, in [0, 1].
    ///
    /// # Errors
    /// A runtime failure or an output off the contract.
    pub fn probability(&self, rgb: &RgbImage) -> Result<Image<f32>> {
        let crop = Crop::letterbox(rgb.width(), rgb.height());
        let out = self.net.run(
            crop.tensor(rgb, INPUT),
            &[("person", &[1, INPUT as i64, INPUT as i64, 1])],
        )?;
        Ok(crop.map_back(&out[0], INPUT, rgb.width(), rgb.height(), 0.0))
    }
}
