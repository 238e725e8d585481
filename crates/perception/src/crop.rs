//! Square image windows resampled to a network's input, and network coordinates mapped back.
//! Coordinates are continuous: pixel (x, y) covers [x, x + 1) × [y, y + 1), so its centre is at
//! (x + ½, y + ½); outside the image the window is black (MediaPipe pads with zeros).

use ndarray::Array4;
use splat_core::{Image, RgbImage};

/// An upright square window: centre and side in continuous image coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crop {
    /// Centre x.
    pub cx: f32,
    /// Centre y.
    pub cy: f32,
    /// Side length (pixels of the image).
    pub side: f32,
}

impl Crop {
    /// The smallest square holding the whole `width`×`height` image, centred (letterboxing).
    pub fn letterbox(width: u32, height: u32) -> Self {
        Self {
            cx: 0.5 * width as f32,
            cy: 0.5 * height as f32,
            side: width.max(height) as f32,
        }
    }

    /// A square around the box `[x0, y0, x1, y1]` (inclusive pixels), `scale` times its
    /// longer side.
    pub fn around(bbox: [u32; 4], scale: f32) -> Self {
        let [x0, y0, x1, y1] = bbox.map(|v| v as f32);
        Self {
            cx: 0.5 * (x0 + x1 + 1.0),
            cy: 0.5 * (y0 + y1 + 1.0),
            side: scale * (x1 - x0 + 1.0).max(y1 - y0 + 1.0),
        }
    }

    /// Continuous image coordinates of continuous network coordinates (u, v) ∈ [0, n]².
    pub fn to_image(self, n: usize, u: f32, v: f32) -> (f32, f32) {
        let k = self.side / n as f32;
        (
            self.cx - 0.5 * self.side + u * k,
            self.cy - 0.5 * self.side + v * k,
        )
    }

    /// Continuous network coordinates of continuous image coordinates.
    pub fn to_network(self, n: usize, x: f32, y: f32) -> (f32, f32) {
        let k = n as f32 / self.side;
        (
            (x - self.cx + 0.5 * self.side) * k,
            (y - self.cy + 0.5 * self.side) * k,
        )
    }

    /// The window resampled (bilinearly) to a [1, n, n, 3] tensor in [0, 1].
    pub fn tensor(&self, img: &RgbImage, n: usize) -> Array4<f32> {
        let mut t = Array4::zeros((1, n, n, 3));
        for v in 0..n {
            for u in 0..n {
                let (x, y) = self.to_image(n, u as f32 + 0.5, v as f32 + 0.5);
                let c = bilinear_rgb(img, x - 0.5, y - 0.5);
                for ch in 0..3 {
                    t[[0, v, u, ch]] = c[ch];
                }
            }
        }
        t
    }

    /// A network's n×n map (row-major) sampled back at every pixel centre of a
    /// `width`×`height` image; pixels outside the window get `outside`.
    pub fn map_back(
        &self,
        map: &[f32],
        n: usize,
        width: u32,
        height: u32,
        outside: f32,
    ) -> Image<f32> {
        let data = (0..width as usize * height as usize)
            .map(|i| {
                let (x, y) = (
                    (i % width as usize) as f32 + 0.5,
                    (i / width as usize) as f32 + 0.5,
                );
                let (u, v) = self.to_network(n, x, y);
                if u < 0.0 || v < 0.0 || u > n as f32 || v > n as f32 {
                    return outside;
                }
                bilinear(map, n, n, u - 0.5, v - 0.5)
            })
            .collect();
        Image::from_vec(width, height, data).expect("sized by construction")
    }
}

/// Bilinear sample of a row-major `w`×`h` map at pixel-centre coordinates, edges clamped.
fn bilinear(map: &[f32], w: usize, h: usize, x: f32, y: f32) -> f32 {
    let x = x.clamp(0.0, (w - 1) as f32);
    let y = y.clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let at = |xx: usize, yy: usize| map[yy * w + xx];
    (1.0 - fy) * ((1.0 - fx) * at(x0, y0) + fx * at(x1, y0))
        + fy * ((1.0 - fx) * at(x0, y1) + fx * at(x1, y1))
}

/// Bilinear colour at pixel-centre coordinates; black beyond half a pixel outside.
pub(crate) fn bilinear_rgb(img: &RgbImage, x: f32, y: f32) -> [f32; 3] {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (x0, y0) = (x.floor() as i64, y.floor() as i64);
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let at = |xx: i64, yy: i64| -> [f32; 3] {
        if xx < 0 || yy < 0 || xx >= w || yy >= h {
            [0.0; 3]
        } else {
            *img.get(xx as u32, yy as u32)
        }
    };
    let (a, b, c, d) = (
        at(x0, y0),
        at(x0 + 1, y0),
        at(x0, y0 + 1),
        at(x0 + 1, y0 + 1),
    );
    std::array::from_fn(|k| {
        (1.0 - fy) * ((1.0 - fx) * a[k] + fx * b[k]) + fy * ((1.0 - fx) * c[k] + fx * d[k])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_and_network_coordinates_invert_each_other() {
        let c = Crop::around([100, 50, 199, 249], 1.25);
        assert_eq!((c.cx, c.cy, c.side), (150.0, 150.0, 250.0));
        let (x, y) = c.to_image(256, 12.5, 200.0);
        let (u, v) = c.to_network(256, x, y);
        assert!((u - 12.5).abs() < 1e-4 && (v - 200.0).abs() < 1e-4);
        let l = Crop::letterbox(640, 480);
        assert_eq!(l.to_image(256, 0.0, 0.0), (0.0, -80.0));
        assert_eq!(l.to_image(256, 256.0, 256.0), (640.0, 560.0));
    }

    #[test]
    fn a_letterboxed_image_round_trips_through_the_network_grid() {
        // A horizontal ramp survives tensor → map_back (up to resampling blur).
        let (w, h) = (64u32, 48u32);
        let img = Image::from_vec(
            w,
            h,
            (0..w * h).map(|i| [(i % w) as f32 / w as f32; 3]).collect(),
        )
        .unwrap();
        let l = Crop::letterbox(w, h);
        let t = l.tensor(&img, 64);
        // Rows of the black bars above and below are zero.
        assert_eq!(t[[0, 0, 30, 0]], 0.0);
        assert!(t[[0, 32, 30, 0]] > 0.4);
        let map: Vec<f32> = (0..64 * 64).map(|i| t[[0, i / 64, i % 64, 0]]).collect();
        let back = l.map_back(&map, 64, w, h, -1.0);
        let worst = (0..w * h)
            .map(|i| (back.as_slice()[i as usize] - img.as_slice()[i as usize][0]).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-5, "{worst}");
    }
}
