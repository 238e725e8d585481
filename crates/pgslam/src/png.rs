//! Renders and masks as PNG: the files `pgslam render` writes and the images of the MCAP log.

use std::path::Path;

use splat_core::{Mask, RgbImage};

use crate::{Error, Result};

/// An 8-bit copy of `img` (values as rendered, clamped to [0, 1]).
pub(crate) fn to_rgb8(img: &RgbImage) -> image::RgbImage {
    let (w, h) = img.size();
    image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb(
            img.get(x, y)
                .map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8),
        )
    })
}

/// `mask` as an 8-bit image: 255 where set.
pub(crate) fn mask_to_gray8(mask: &Mask) -> image::GrayImage {
    let (w, h) = mask.size();
    image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([if *mask.get(x, y) { 255 } else { 0 }])
    })
}

/// `img` encoded as PNG in memory.
pub(crate) fn encode_rgb(img: &RgbImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    to_rgb8(img)
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("PNG encoding into memory cannot fail");
    bytes
}

/// Writes `img` to `path` as PNG.
///
/// # Errors
/// [`Error::Io`] naming the file.
pub fn write_rgb_png(path: &Path, img: &RgbImage) -> Result<()> {
    to_rgb8(img).save(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })
}
