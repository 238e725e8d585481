//! The dense flow field: a displacement (u, v) in pixels and a confidence per pixel.

use rayon::prelude::*;

use crate::{Error, Result};

/// Dense optical flow from image A to image B: pixel (x, y) of A moves to (x + u, y + v) in
/// B. `confidence` is in [0, 1]; 0 marks a pixel whose flow is not to be used (occluded,
/// inconsistent, outside the model's input).
#[derive(Clone, Debug, PartialEq)]
pub struct FlowField {
    width: u32,
    height: u32,
    uv: Vec<[f32; 2]>,
    confidence: Vec<f32>,
}

impl FlowField {
    /// A zero flow of full confidence.
    pub fn zeros(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            uv: vec![[0.0; 2]; n],
            confidence: vec![1.0; n],
        }
    }

    /// A field from row-major displacements, every confidence 1.
    ///
    /// # Errors
    /// When `uv` does not hold `width × height` entries.
    pub fn from_uv(width: u32, height: u32, uv: Vec<[f32; 2]>) -> Result<Self> {
        let n = width as usize * height as usize;
        if uv.len() != n {
            return Err(Error::Size(format!(
                "{} displacements for a {width}×{height} field",
                uv.len()
            )));
        }
        Ok(Self {
            width,
            height,
            uv,
            confidence: vec![1.0; n],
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

    /// The displacement of pixel (x, y).
    pub fn get(&self, x: u32, y: u32) -> [f32; 2] {
        self.uv[self.index(x, y)]
    }

    /// The confidence of pixel (x, y).
    pub fn confidence(&self, x: u32, y: u32) -> f32 {
        self.confidence[self.index(x, y)]
    }

    /// Row-major displacements.
    pub fn uv(&self) -> &[[f32; 2]] {
        &self.uv
    }

    /// Row-major displacements, mutable.
    pub fn uv_mut(&mut self) -> &mut [[f32; 2]] {
        &mut self.uv
    }

    /// Row-major confidences.
    pub fn confidences(&self) -> &[f32] {
        &self.confidence
    }

    /// Row-major confidences, mutable.
    pub fn confidences_mut(&mut self) -> &mut [f32] {
        &mut self.confidence
    }

    /// The displacement at a real-valued position, bilinear, clamped to the border.
    pub fn sample(&self, x: f32, y: f32) -> [f32; 2] {
        let (w, h) = (self.width as f32, self.height as f32);
        let x = x.clamp(0.0, w - 1.0);
        let y = y.clamp(0.0, h - 1.0);
        let (x0, y0) = (x.floor() as u32, y.floor() as u32);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let lerp =
            |a: [f32; 2], b: [f32; 2], t: f32| [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
        let top = lerp(self.get(x0, y0), self.get(x1, y0), fx);
        let bottom = lerp(self.get(x0, y1), self.get(x1, y1), fx);
        lerp(top, bottom, fy)
    }

    /// The field resampled to `width × height` (bilinear, pixel centres aligned) with the
    /// displacements scaled by the size ratio; confidences are resampled nearest.
    pub fn resized(&self, width: u32, height: u32) -> Self {
        let (sx, sy) = (
            self.width as f32 / width as f32,
            self.height as f32 / height as f32,
        );
        // Source columns/rows, bilinear fractions and nearest index of every output
        // column/row, computed once.
        let taps = |n: u32, scale: f32, len: u32| -> Vec<(usize, usize, f32, usize)> {
            (0..n)
                .map(|i| {
                    let f = ((i as f32 + 0.5) * scale - 0.5).clamp(0.0, (len - 1) as f32);
                    let i0 = f as usize;
                    let i1 = (i0 + 1).min(len as usize - 1);
                    (
                        i0,
                        i1,
                        f - i0 as f32,
                        (f.round() as usize).min(len as usize - 1),
                    )
                })
                .collect()
        };
        let (cols, rows) = (taps(width, sx, self.width), taps(height, sy, self.height));
        let mut out = Self::zeros(width, height);
        let (w, sw) = (width as usize, self.width as usize);
        out.uv
            .par_chunks_mut(w)
            .zip(out.confidence.par_chunks_mut(w))
            .zip(rows.par_iter())
            .for_each(|((uv, conf), &(y0, y1, fy, ny))| {
                let (top, bottom) = (&self.uv[y0 * sw..][..sw], &self.uv[y1 * sw..][..sw]);
                let near = &self.confidence[ny * sw..][..sw];
                for ((o, c), &(x0, x1, fx, nx)) in uv.iter_mut().zip(conf.iter_mut()).zip(&cols) {
                    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
                    let at = |k: usize| {
                        lerp(
                            lerp(top[x0][k], top[x1][k], fx),
                            lerp(bottom[x0][k], bottom[x1][k], fx),
                            fy,
                        )
                    };
                    *o = [at(0) / sx, at(1) / sy];
                    *c = near[nx];
                }
            });
        out
    }

    /// Mean endpoint error against `truth` over the pixels where `valid` holds (all when
    /// `None`).
    ///
    /// # Errors
    /// When sizes differ or no pixel is valid.
    pub fn endpoint_error(&self, truth: &FlowField, valid: Option<&[bool]>) -> Result<f64> {
        if (self.width, self.height) != (truth.width, truth.height) {
            return Err(Error::Size(format!(
                "flow {}×{} vs truth {}×{}",
                self.width, self.height, truth.width, truth.height
            )));
        }
        if valid.is_some_and(|v| v.len() != self.uv.len()) {
            return Err(Error::Size("validity mask size".into()));
        }
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (i, (a, b)) in self.uv.iter().zip(&truth.uv).enumerate() {
            if valid.is_none_or(|v| v[i]) {
                sum += f64::from(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
                n += 1;
            }
        }
        if n == 0 {
            return Err(Error::Invalid("no valid pixel to compare".into()));
        }
        Ok(sum / n as f64)
    }

    fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }
}
