//! A single-channel f32 image with the few operations the flow methods need.

use rayon::prelude::*;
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
            .par_iter()
            .map(|p| 255.0 * (0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]))
            .collect();
        Self { w, h, data }
    }

    /// The value at (x, y) (the tests' reader; the flow code indexes rows directly).
    #[cfg(test)]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.w + x]
    }

    /// 2×2 box average (exact area resampling for a factor of two), odd edges dropped.
    pub fn half(&self) -> Self {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut out = Self::new(w, h);
        out.data
            .par_chunks_mut(w.max(1))
            .enumerate()
            .for_each(|(y, row)| {
                let (a, b) = (
                    &self.data[2 * y * self.w..(2 * y + 1) * self.w],
                    &self.data[(2 * y + 1) * self.w..(2 * y + 2) * self.w],
                );
                for (x, o) in row.iter_mut().enumerate() {
                    *o = 0.25 * (a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1]);
                }
            });
        out
    }

    /// Sobel gradients normalised to intensity per pixel (÷ 8), replicated borders.
    pub fn gradients(&self) -> (Self, Self) {
        let (w, h) = (self.w, self.h);
        let mut gx = Self::new(w, h);
        let mut gy = Self::new(w, h);
        gx.data
            .par_chunks_mut(w)
            .zip(gy.data.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (rx, ry))| {
                let row = |y: usize| &self.data[y * w..(y + 1) * w];
                let (up, mid, dn) = (row(y.saturating_sub(1)), row(y), row((y + 1).min(h - 1)));
                // Vertical [1 2 1] smoothing and difference per column, then horizontal passes.
                let s: Vec<f32> = (0..w).map(|x| up[x] + 2.0 * mid[x] + dn[x]).collect();
                let d: Vec<f32> = (0..w).map(|x| dn[x] - up[x]).collect();
                for x in 0..w {
                    let (l, r) = (x.saturating_sub(1), (x + 1).min(w - 1));
                    rx[x] = (s[r] - s[l]) / 8.0;
                    ry[x] = (d[l] + 2.0 * d[x] + d[r]) / 8.0;
                }
            });
        (gx, gy)
    }

    /// A copy with `b` pixels of replicated border on every side.
    pub fn padded(&self, b: usize) -> Self {
        let (w, h) = (self.w + 2 * b, self.h + 2 * b);
        let mut out = Self::new(w, h);
        out.data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let src = &self.data[y.saturating_sub(b).min(self.h - 1) * self.w..][..self.w];
            row[..b].fill(src[0]);
            row[b..b + self.w].copy_from_slice(src);
            row[b + self.w..].fill(src[self.w - 1]);
        });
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
        let half = p.half();
        assert_eq!((half.w, half.h), (4, 3));
        assert!((half.at(1, 1) - (3.0 * 2.5 - 2.0 * 2.5)).abs() < 1e-5);
        let pad = p.padded(2);
        assert_eq!(pad.at(0, 0), p.at(0, 0));
        assert_eq!(pad.at(11, 9), p.at(7, 5));
    }
}
