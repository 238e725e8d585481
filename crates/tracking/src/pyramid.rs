//! Image pyramids of intensity and depth for coarse-to-fine alignment.

use splat_core::{DepthImage, Image, Intrinsics, RgbImage};

/// One pyramid level: intensity, its gradients, depth, and the level's intrinsics.
#[derive(Clone, Debug)]
pub struct Level {
    /// Luminance in [0, 1].
    pub intensity: Image<f32>,
    /// Central-difference gradients of `intensity` (0 on the border).
    pub grad_x: Image<f32>,
    /// See `grad_x`.
    pub grad_y: Image<f32>,
    /// Depth in metres, 0 = invalid.
    pub depth: DepthImage,
    /// Central-difference depth gradients where both neighbours are valid, else 0.
    pub depth_grad_x: Image<f32>,
    /// See `depth_grad_x`.
    pub depth_grad_y: Image<f32>,
    /// Intrinsics of this level.
    pub intrinsics: Intrinsics,
}

/// Rec. 601 luminance.
pub fn luminance(rgb: &RgbImage) -> Image<f32> {
    let data = rgb
        .as_slice()
        .iter()
        .map(|p| 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2])
        .collect();
    Image::from_vec(rgb.width(), rgb.height(), data).expect("same size")
}

fn gradients(img: &Image<f32>, valid: impl Fn(f32) -> bool) -> (Image<f32>, Image<f32>) {
    let (w, h) = img.size();
    let mut gx = Image::new(w, h, 0.0f32);
    let mut gy = Image::new(w, h, 0.0f32);
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let (l, r) = (*img.get(x - 1, y), *img.get(x + 1, y));
            let (u, d) = (*img.get(x, y - 1), *img.get(x, y + 1));
            if valid(l) && valid(r) {
                *gx.get_mut(x, y) = 0.5 * (r - l);
            }
            if valid(u) && valid(d) {
                *gy.get_mut(x, y) = 0.5 * (d - u);
            }
        }
    }
    (gx, gy)
}

/// 2×2 box average of intensity; depth averages only valid samples (an edge keeps no mixed
/// depth: a block with fewer than two valid samples is invalid).
fn downsample(intensity: &Image<f32>, depth: &DepthImage) -> (Image<f32>, DepthImage) {
    let (w, h) = (intensity.width() / 2, intensity.height() / 2);
    let mut i2 = Image::new(w, h, 0.0f32);
    let mut d2 = Image::new(w, h, 0.0f32);
    for y in 0..h {
        for x in 0..w {
            let (mut s, mut ds, mut n) = (0.0, 0.0, 0);
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                s += *intensity.get(2 * x + dx, 2 * y + dy);
                let d = *depth.get(2 * x + dx, 2 * y + dy);
                if d > 0.0 {
                    ds += d;
                    n += 1;
                }
            }
            *i2.get_mut(x, y) = 0.25 * s;
            *d2.get_mut(x, y) = if n >= 2 { ds / n as f32 } else { 0.0 };
        }
    }
    (i2, d2)
}

fn level(intensity: Image<f32>, depth: DepthImage, intrinsics: Intrinsics) -> Level {
    let (grad_x, grad_y) = gradients(&intensity, |_| true);
    let (depth_grad_x, depth_grad_y) = gradients(&depth, |d| d > 0.0);
    Level {
        intensity,
        grad_x,
        grad_y,
        depth,
        depth_grad_x,
        depth_grad_y,
        intrinsics,
    }
}

/// A pyramid of `levels` levels (at least one), finest first.
pub fn build(
    intensity: Image<f32>,
    depth: DepthImage,
    intrinsics: Intrinsics,
    levels: usize,
) -> Vec<Level> {
    let mut out = vec![level(intensity, depth, intrinsics)];
    while out.len() < levels {
        let prev = out.last().expect("non-empty");
        // A level under 8 px says nothing about the pose; a small image gets fewer levels.
        if prev.intrinsics.width < 16 || prev.intrinsics.height < 16 {
            break;
        }
        let (i2, d2) = downsample(&prev.intensity, &prev.depth);
        let k = prev.intrinsics.downscaled(2);
        out.push(level(i2, d2, k));
    }
    out
}

/// `labels` and its halvings by nearest sampling, `levels` in all, finest first (labels do
/// not average).
pub fn labels(labels: &Image<u32>, levels: usize) -> Vec<Image<u32>> {
    let mut out = vec![labels.clone()];
    while out.len() < levels {
        let prev = out.last().expect("non-empty");
        let (w, h) = prev.size();
        let mut next = Image::new(w / 2, h / 2, 0);
        for y in 0..h / 2 {
            for x in 0..w / 2 {
                *next.get_mut(x, y) = *prev.get(2 * x, 2 * y);
            }
        }
        out.push(next);
    }
    out
}

/// Bilinear interpolation weights at one position, reusable for every image of a level
/// (intensity, gradients, depth) so they are computed once per residual.
#[derive(Clone, Copy, Debug)]
pub struct Bilinear {
    index: usize,
    width: usize,
    fx: f32,
    fy: f32,
}

impl Bilinear {
    /// Weights at (x, y) in a `width × height` image; `None` outside the interior.
    #[inline]
    pub fn at(width: u32, height: u32, x: f32, y: f32) -> Option<Self> {
        let (x0, y0) = (x.floor(), y.floor());
        if !(x0 >= 0.0 && y0 >= 0.0 && x0 + 1.0 < width as f32 && y0 + 1.0 < height as f32) {
            return None;
        }
        Some(Self {
            index: y0 as usize * width as usize + x0 as usize,
            width: width as usize,
            fx: x - x0,
            fy: y - y0,
        })
    }

    /// The four neighbours' values.
    #[inline]
    fn corners(&self, img: &Image<f32>) -> [f32; 4] {
        let d = img.as_slice();
        let i = self.index;
        [d[i], d[i + 1], d[i + self.width], d[i + self.width + 1]]
    }

    /// Interpolated value of `img`.
    #[inline]
    pub fn sample(&self, img: &Image<f32>) -> f32 {
        let [a, b, c, d] = self.corners(img);
        (a * (1.0 - self.fx) + b * self.fx) * (1.0 - self.fy)
            + (c * (1.0 - self.fx) + d * self.fx) * self.fy
    }

    /// Interpolated depth where all four neighbours are valid (no mixing across edges).
    #[inline]
    pub fn sample_depth(&self, depth: &Image<f32>) -> Option<f32> {
        self.corners(depth)
            .iter()
            .all(|&v| v > 0.0)
            .then(|| self.sample(depth))
    }
}
