//! A single-channel f32 image with the few operations the flow methods need.

use splat_core::RgbImage;

/// Row-major single-channel image.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Plane {
    pub w: usize,
    pub h: usize,
    pub data: Vec<f32>,
}

impl Plane {
    pub fn new(w: usize, h: usize) -> Self {
        Self {
            w,
            h,
            data: vec![0.0; w * h],
        }
    }

    /// Rec. 601 luminance on the 0–255 scale (the scale the DIS parameters are stated in).
    pub fn gray(rgb: &RgbImage) -> Self {
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let data = rgb
            .as_slice()
            .iter()
            .map(|p| 255.0 * (0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]))
            .collect();
        Self { w, h, data }
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.w + x]
    }

    /// Value at a real position, bilinear, clamped to the border.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let x = x.clamp(0.0, (self.w - 1) as f32);
        let y = y.clamp(0.0, (self.h - 1) as f32);
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let top = self.at(x0, y0) + (self.at(x1, y0) - self.at(x0, y0)) * fx;
        let bottom = self.at(x0, y1) + (self.at(x1, y1) - self.at(x0, y1)) * fx;
        top + (bottom - top) * fy
    }

    /// 2×2 box average (exact area resampling for a factor of two), odd edges dropped.
    pub fn half(&self) -> Self {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut out = Self::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let s = self.at(2 * x, 2 * y)
                    + self.at(2 * x + 1, 2 * y)
                    + self.at(2 * x, 2 * y + 1)
                    + self.at(2 * x + 1, 2 * y + 1);
                out.data[y * w + x] = 0.25 * s;
            }
        }
        out
    }

    /// Sobel gradients normalised to intensity per pixel (÷ 8), replicated borders.
    pub fn gradients(&self) -> (Self, Self) {
        let (w, h) = (self.w, self.h);
        let mut gx = Self::new(w, h);
        let mut gy = Self::new(w, h);
        let at = |x: isize, y: isize| {
            self.at(
                x.clamp(0, w as isize - 1) as usize,
                y.clamp(0, h as isize - 1) as usize,
            )
        };
        for y in 0..h as isize {
            for x in 0..w as isize {
                let dx = (at(x + 1, y - 1) + 2.0 * at(x + 1, y) + at(x + 1, y + 1))
                    - (at(x - 1, y - 1) + 2.0 * at(x - 1, y) + at(x - 1, y + 1));
                let dy = (at(x - 1, y + 1) + 2.0 * at(x, y + 1) + at(x + 1, y + 1))
                    - (at(x - 1, y - 1) + 2.0 * at(x, y - 1) + at(x + 1, y - 1));
                let i = y as usize * w + x as usize;
                gx.data[i] = dx / 8.0;
                gy.data[i] = dy / 8.0;
            }
        }
        (gx, gy)
    }

    /// A copy with `b` pixels of replicated border on every side.
    pub fn padded(&self, b: usize) -> Self {
        let (w, h) = (self.w + 2 * b, self.h + 2 * b);
        let mut out = Self::new(w, h);
        for y in 0..h {
            let sy = y.saturating_sub(b).min(self.h - 1);
            for x in 0..w {
                let sx = x.saturating_sub(b).min(self.w - 1);
                out.data[y * w + x] = self.at(sx, sy);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_of_a_ramp_are_its_slope() {
        let mut p = Plane::new(8, 6);
        for y in 0..6 {
            for x in 0..8 {
                p.data[y * 8 + x] = 3.0 * x as f32 - 2.0 * y as f32;
            }
        }
        let (gx, gy) = p.gradients();
        assert!((gx.at(4, 3) - 3.0).abs() < 1e-6 && (gy.at(4, 3) + 2.0).abs() < 1e-6);
        assert!((p.sample(2.5, 1.25) - (7.5 - 2.5)).abs() < 1e-5);
        let half = p.half();
        assert_eq!((half.w, half.h), (4, 3));
        assert!((half.at(1, 1) - (3.0 * 2.5 - 2.0 * 2.5)).abs() < 1e-5);
        let pad = p.padded(2);
        assert_eq!(pad.at(0, 0), p.at(0, 0));
        assert_eq!(pad.at(11, 9), p.at(7, 5));
    }
}
