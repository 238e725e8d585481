//! Reading images for flow (8- or 16-bit PNG/JPEG, grey or colour) as RGB in [0, 1].

use std::path::Path;

use splat_core::RgbImage;

use crate::{Error, Result};

/// Reads an image file as RGB in [0, 1].
///
/// # Errors
/// A missing, unreadable or undecodable file, named in the error.
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    let img = image::open(path).map_err(|e| match e {
        image::ImageError::IoError(error) => Error::Io {
            path: path.to_path_buf(),
            error,
        },
        other => Error::Format {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    })?;
    let rgb = img.to_rgb32f();
    let (w, h) = rgb.dimensions();
    let data = rgb.pixels().map(|p| p.0).collect();
    RgbImage::from_vec(w, h, data).map_err(|e| Error::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
