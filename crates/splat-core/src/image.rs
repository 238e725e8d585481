//! Row-major images and RGB-D frames.

use crate::{Error, Intrinsics, Result};

/// A row-major image of `width × height` pixels of type `T`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Image<T> {
    width: u32,
    height: u32,
    data: Vec<T>,
}

/// Linear RGB colour in [0, 1] per channel.
pub type RgbImage = Image<[f32; 3]>;
/// Depth along the optical axis in metres; 0 marks an invalid pixel.
pub type DepthImage = Image<f32>;
/// A per-pixel selection (`true` = selected).
pub type Mask = Image<bool>;

impl<T: Clone> Image<T> {
    /// An image filled with `value`.
    pub fn new(width: u32, height: u32, value: T) -> Self {
        Self {
            width,
            height,
            data: vec![value; width as usize * height as usize],
        }
    }
}

impl<T> Image<T> {
    /// Wraps row-major pixel data.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when `data.len() != width * height`.
    pub fn from_vec(width: u32, height: u32, data: Vec<T>) -> Result<Self> {
        let expected = width as usize * height as usize;
        if data.len() != expected {
            return Err(Error::SizeMismatch {
                what: "image data".into(),
                expected: format!("{width}×{height} = {expected} pixels"),
                got: data.len().to_string(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `(width, height)`.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Row-major pixels.
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// Mutable row-major pixels.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Consumes the image into its row-major pixels.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// The pixel at column `x`, row `y`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    pub fn get(&self, x: u32, y: u32) -> &T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside image"
        );
        &self.data[y as usize * self.width as usize + x as usize]
    }

    /// Mutable pixel at column `x`, row `y`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    pub fn get_mut(&mut self, x: u32, y: u32) -> &mut T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside image"
        );
        &mut self.data[y as usize * self.width as usize + x as usize]
    }

    /// The `w × h` window whose top-left pixel is `(x0, y0)`.
    ///
    /// # Panics
    /// If the window does not lie inside the image.
    pub fn crop(&self, x0: u32, y0: u32, w: u32, h: u32) -> Self
    where
        T: Clone,
    {
        assert!(
            x0 + w <= self.width && y0 + h <= self.height,
            "window {w}×{h} at ({x0}, {y0}) outside a {}×{} image",
            self.width,
            self.height
        );
        let data = (y0..y0 + h)
            .flat_map(|y| self.row(y)[x0 as usize..(x0 + w) as usize].iter().cloned())
            .collect();
        Self {
            width: w,
            height: h,
            data,
        }
    }

    /// Row `y` as a slice.
    pub fn row(&self, y: u32) -> &[T] {
        let w = self.width as usize;
        &self.data[y as usize * w..(y as usize + 1) * w]
    }

    /// Errors unless `self` is `width × height`; `what` names the image in the message.
    pub(crate) fn check_size(&self, what: &str, width: u32, height: u32) -> Result<()> {
        if self.size() != (width, height) {
            return Err(Error::SizeMismatch {
                what: what.into(),
                expected: format!("{width}×{height}"),
                got: format!("{}×{}", self.width, self.height),
            });
        }
        Ok(())
    }
}

/// An axis-aligned pixel rectangle: columns `x..x + width`, rows `y..y + height`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub x: u32,
    /// First row.
    pub y: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl PixelRect {
    /// The whole `width × height` image.
    pub fn full(width: u32, height: u32) -> Self {
        Self {
            x: 0,
            y: 0,
            width,
            height,
        }
    }

    /// Whether the rectangle lies inside a `width × height` image and is not empty.
    pub fn fits_in(&self, width: u32, height: u32) -> bool {
        self.width > 0
            && self.height > 0
            && self.x.checked_add(self.width).is_some_and(|r| r <= width)
            && self.y.checked_add(self.height).is_some_and(|b| b <= height)
    }
}

/// One timestamped, registered RGB-D observation.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Frame {
    /// Capture time in seconds (the dataset's clock).
    pub timestamp_s: f64,
    /// Colour image.
    pub rgb: RgbImage,
    /// Depth in metres, registered to `rgb`; 0 = no measurement.
    pub depth: DepthImage,
    /// Intrinsics of both images.
    pub intrinsics: Intrinsics,
}

impl Frame {
    /// A frame whose images and intrinsics agree in size.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when the images differ from each other or from the intrinsics,
    /// [`Error::InvalidOption`] for a non-finite timestamp.
    pub fn try_new(
        timestamp_s: f64,
        rgb: RgbImage,
        depth: DepthImage,
        intrinsics: Intrinsics,
    ) -> Result<Self> {
        if !timestamp_s.is_finite() {
            return Err(Error::InvalidOption {
                reason: format!("frame timestamp {timestamp_s} is not finite"),
            });
        }
        rgb.check_size("frame colour image", intrinsics.width, intrinsics.height)?;
        depth.check_size("frame depth image", intrinsics.width, intrinsics.height)?;
        Ok(Self {
            timestamp_s,
            rgb,
            depth,
            intrinsics,
        })
    }
}

impl Frame {
    /// The `w × h` window of the frame at `(x0, y0)`, with the intrinsics of that window
    /// ([`Intrinsics::cropped`]): a region (an item's patch) renders and compares at its own
    /// size.
    ///
    /// # Panics
    /// If the window does not lie inside the frame.
    pub fn cropped(&self, x0: u32, y0: u32, w: u32, h: u32) -> Frame {
        Frame {
            timestamp_s: self.timestamp_s,
            rgb: self.rgb.crop(x0, y0, w, h),
            depth: self.depth.crop(x0, y0, w, h),
            intrinsics: self.intrinsics.cropped(x0, y0, w, h),
        }
    }

    /// The frame at 1/`factor` resolution (pyramids, `--resolution half`): colour averaged
    /// over `factor × factor` blocks, depth averaged over the block's valid pixels (invalid when
    /// fewer than half are valid, so no depth is invented at holes), intrinsics via
    /// [`Intrinsics::downscaled`].
    ///
    /// # Panics
    /// If `factor` is zero or larger than the image.
    pub fn downscaled(&self, factor: u32) -> Frame {
        let k = self.intrinsics.downscaled(factor);
        let (w, h) = (k.width, k.height);
        let n = (factor * factor) as f32;
        let mut rgb = Vec::with_capacity((w * h) as usize);
        let mut depth = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                let (mut c, mut d, mut valid) = ([0.0f32; 3], 0.0f32, 0u32);
                for dy in 0..factor {
                    for dx in 0..factor {
                        let (sx, sy) = (x * factor + dx, y * factor + dy);
                        let p = self.rgb.get(sx, sy);
                        for ch in 0..3 {
                            c[ch] += p[ch];
                        }
                        let z = *self.depth.get(sx, sy);
                        if z > 0.0 {
                            d += z;
                            valid += 1;
                        }
                    }
                }
                rgb.push(c.map(|v| v / n));
                depth.push(if 2 * valid >= factor * factor {
                    d / valid as f32
                } else {
                    0.0
                });
            }
        }
        Frame {
            timestamp_s: self.timestamp_s,
            rgb: Image::from_vec(w, h, rgb).expect("sized"),
            depth: Image::from_vec(w, h, depth).expect("sized"),
            intrinsics: k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_vec_checks_the_pixel_count() {
        assert!(Image::from_vec(2, 2, vec![0.0f32; 3]).is_err());
        let img = Image::from_vec(2, 2, vec![0.0f32, 1.0, 2.0, 3.0]).unwrap();
        assert_eq!(*img.get(1, 1), 3.0);
        assert_eq!(img.row(1), &[2.0, 3.0]);
    }

    #[test]
    fn downscaling_averages_and_keeps_holes() {
        let k = Intrinsics::try_new(10.0, 10.0, 1.5, 1.5, 4, 4).unwrap();
        let mut depth = DepthImage::new(4, 4, 2.0);
        for (x, y) in [(0, 0), (1, 0), (0, 1)] {
            *depth.get_mut(x, y) = 0.0;
        }
        let f = Frame::try_new(0.0, RgbImage::new(4, 4, [0.5; 3]), depth, k)
            .unwrap()
            .downscaled(2);
        assert_eq!(f.depth.as_slice(), &[0.0, 2.0, 2.0, 2.0]);
        assert_eq!(f.intrinsics.width, 2);
        assert_eq!(f.rgb.get(1, 1), &[0.5; 3]);
    }

    #[test]
    fn frame_rejects_mismatched_images() {
        let k = Intrinsics::try_new(1.0, 1.0, 0.0, 0.0, 4, 3).unwrap();
        let rgb = RgbImage::new(4, 3, [0.0; 3]);
        assert!(Frame::try_new(0.0, rgb.clone(), DepthImage::new(3, 4, 0.0), k).is_err());
        assert!(Frame::try_new(f64::NAN, rgb.clone(), DepthImage::new(4, 3, 0.0), k).is_err());
        assert!(Frame::try_new(1.0, rgb, DepthImage::new(4, 3, 0.0), k).is_ok());
    }
}
