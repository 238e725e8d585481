//! Loading colour and depth images, with errors that name the file.

use std::path::Path;

use splat_core::{DepthImage, Image, RgbImage};

use crate::{Error, Result};

fn bad(path: &Path, reason: String) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        reason,
    }
}

fn open(path: &Path) -> Result<image::DynamicImage> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    image::load_from_memory(&bytes).map_err(|e| bad(path, format!("cannot decode image: {e}")))
}

fn check_size(path: &Path, got: (u32, u32), want: (u32, u32)) -> Result<()> {
    if got != want {
        return Err(bad(
            path,
            format!(
                "image is {}×{}, the camera says {}×{}",
                got.0, got.1, want.0, want.1
            ),
        ));
    }
    Ok(())
}

/// An image file (8- or 16-bit PNG or JPEG, grey or colour) as RGB in [0, 1].
///
/// # Errors
/// A missing, unreadable or undecodable file, named in the error.
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    let img = open(path)?.to_rgb32f();
    let (w, h) = img.dimensions();
    let data = img.pixels().map(|p| p.0).collect();
    Ok(Image::from_vec(w, h, data).expect("decoded size"))
}

/// A colour image of the camera's `size` (see [`read_rgb`]).
pub(crate) fn load_rgb(path: &Path, size: (u32, u32)) -> Result<RgbImage> {
    let rgb = read_rgb(path)?;
    check_size(path, rgb.size(), size)?;
    Ok(rgb)
}

/// A 16-bit depth PNG of the camera's `size`, in metres (see [`read_depth`]).
pub(crate) fn load_depth(path: &Path, size: (u32, u32), depth_scale: f32) -> Result<DepthImage> {
    let depth = read_depth(path, depth_scale)?;
    check_size(path, depth.size(), size)?;
    Ok(depth)
}

/// A 16-bit single-channel depth PNG in metres: `value / depth_scale` (TUM: 5000 per metre),
/// 0 stays 0 = invalid.
///
/// # Errors
/// An unreadable file, or one that is not 16-bit single-channel, naming the file.
pub fn read_depth(path: &Path, depth_scale: f32) -> Result<DepthImage> {
    let img = open(path)?;
    let img = match img {
        image::DynamicImage::ImageLuma16(i) => i,
        other => {
            return Err(bad(
                path,
                format!(
                    "depth must be a 16-bit single-channel PNG, found {:?}",
                    other.color()
                ),
            ));
        }
    };
    let (w, h) = img.dimensions();
    let data = img
        .pixels()
        .map(|p| f32::from(p.0[0]) / depth_scale)
        .collect();
    Ok(Image::from_vec(w, h, data).expect("decoded size"))
}
