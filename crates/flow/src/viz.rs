//! The Middlebury colour coding of flow (Baker et al., IJCV 2011): hue is the direction,
//! saturation the magnitude relative to the largest in the field.

use std::path::Path;

use crate::{Error, FlowField, Result};

/// The colour wheel: red→yellow→green→cyan→blue→magenta→red in 15, 6, 4, 11, 13, 6 steps.
fn wheel() -> Vec<[f32; 3]> {
    let segments: [(usize, [f32; 3], [f32; 3]); 6] = [
        (15, [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]),
        (6, [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]),
        (4, [0.0, 1.0, 0.0], [0.0, 1.0, 1.0]),
        (11, [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]),
        (13, [0.0, 0.0, 1.0], [1.0, 0.0, 1.0]),
        (6, [1.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
    ];
    let mut colours = Vec::with_capacity(55);
    for (n, from, to) in segments {
        for i in 0..n {
            let t = i as f32 / n as f32;
            colours.push(std::array::from_fn(|c| from[c] + (to[c] - from[c]) * t));
        }
    }
    colours
}

/// The colour of one displacement, `max` being the magnitude shown fully saturated.
pub fn color(u: f32, v: f32, max: f32) -> [u8; 3] {
    let wheel = wheel();
    let (u, v) = (u / max.max(1e-6), v / max.max(1e-6));
    let r = (u * u + v * v).sqrt();
    let angle = (-v).atan2(-u) / std::f32::consts::PI; // −1..1
    let k = (angle + 1.0) / 2.0 * (wheel.len() - 1) as f32;
    let (k0, f) = (k.floor() as usize, k - k.floor());
    let k1 = (k0 + 1) % wheel.len();
    std::array::from_fn(|c| {
        let col = (1.0 - f) * wheel[k0][c] + f * wheel[k1][c];
        // Saturation grows with the magnitude; beyond `max` the colour darkens.
        let col = if r <= 1.0 {
            1.0 - r * (1.0 - col)
        } else {
            col * 0.75
        };
        (255.0 * col).round().clamp(0.0, 255.0) as u8
    })
}

/// The field as an RGB image; pixels of confidence 0 are black.
pub fn to_rgb(flow: &FlowField) -> image::RgbImage {
    let max = flow
        .uv()
        .iter()
        .zip(flow.confidences())
        .filter(|(_, c)| **c > 0.0)
        .map(|([u, v], _)| (u * u + v * v).sqrt())
        .fold(0.0f32, f32::max);
    image::RgbImage::from_fn(flow.width(), flow.height(), |x, y| {
        if flow.confidence(x, y) > 0.0 {
            let [u, v] = flow.get(x, y);
            image::Rgb(color(u, v, max))
        } else {
            image::Rgb([0, 0, 0])
        }
    })
}

/// Writes the colour-coded field as a PNG.
///
/// # Errors
/// An encoding or I/O error naming the file.
pub fn write_png(path: &Path, flow: &FlowField) -> Result<()> {
    to_rgb(flow).save(path).map_err(|e| Error::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
