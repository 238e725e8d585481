//! A Kinect-like sensor model applied to the exact render: depth quantised in disparity,
//! noise growing with depth², holes at depth edges and on dark spots, a range limit; colour
//! noise. Seeded, so a seed reproduces every pixel.

/// Sensor options (written to `camera.json`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorModel {
    /// Valid depth range (m).
    pub min_depth_m: f64,
    /// See `min_depth_m`.
    pub max_depth_m: f64,
    /// Depth noise σ(z) = a + b (z − 0.4)² (m), after Nguyen et al. 2012 for Kinect v1.
    pub noise_a: f64,
    /// See `noise_a`.
    pub noise_b: f64,
    /// Baseline × focal (m·px) and sub-pixel steps of the disparity quantisation.
    pub baseline_focal: f64,
    /// See `baseline_focal`.
    pub disparity_steps: f64,
    /// Pixels at a depth discontinuity above this fraction of the depth lose depth with
    /// probability `edge_hole_probability`.
    pub edge_ratio: f64,
    /// See `edge_ratio`.
    pub edge_hole_probability: f64,
    /// Pixels darker than this luminance lose depth with probability `dark_hole_probability`.
    pub dark_luminance: f32,
    /// See `dark_luminance`.
    pub dark_hole_probability: f64,
    /// Colour noise σ per channel.
    pub color_noise: f32,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            min_depth_m: 0.5,
            max_depth_m: 4.5,
            noise_a: 0.0012,
            noise_b: 0.0019,
            baseline_focal: 0.075 * 580.0,
            disparity_steps: 8.0,
            edge_ratio: 0.04,
            edge_hole_probability: 0.7,
            dark_luminance: 0.08,
            dark_hole_probability: 0.5,
            color_noise: 0.01,
        }
    }
}

/// A standard normal sample (Box–Muller).
fn normal(rng: &mut fastrand::Rng) -> f64 {
    let (u, v) = (rng.f64().max(1e-12), rng.f64());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

impl SensorModel {
    /// Measured depth (0 = no measurement) from exact depth and colour.
    pub fn depth(
        &self,
        exact: &[f64],
        color: &[[f32; 3]],
        width: usize,
        rng: &mut fastrand::Rng,
    ) -> Vec<f64> {
        let h = exact.len() / width;
        (0..exact.len())
            .map(|i| {
                let z = exact[i];
                if !(z >= self.min_depth_m && z <= self.max_depth_m) {
                    return 0.0;
                }
                let (x, y) = (i % width, i / width);
                let neighbours = [
                    (x > 0).then(|| exact[i - 1]),
                    (x + 1 < width).then(|| exact[i + 1]),
                    (y > 0).then(|| exact[i - width]),
                    (y + 1 < h).then(|| exact[i + width]),
                ];
                let edge = neighbours
                    .iter()
                    .flatten()
                    .any(|n| (n - z).abs() > self.edge_ratio * z);
                let [r, g, b] = color[i];
                let dark = 0.299 * r + 0.587 * g + 0.114 * b < self.dark_luminance;
                // Draw every random number for every pixel so the stream does not depend on
                // which branch earlier pixels took.
                let (u_edge, u_dark, n) = (rng.f64(), rng.f64(), normal(rng));
                if (edge && u_edge < self.edge_hole_probability)
                    || (dark && u_dark < self.dark_hole_probability)
                {
                    return 0.0;
                }
                let noisy = z + n * (self.noise_a + self.noise_b * (z - 0.4).powi(2));
                let disparity = self.baseline_focal / noisy;
                let q = (disparity * self.disparity_steps).round() / self.disparity_steps;
                if q > 0.0 {
                    self.baseline_focal / q
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Measured colour from the exact one.
    pub fn color(&self, exact: &[[f32; 3]], rng: &mut fastrand::Rng) -> Vec<[f32; 3]> {
        exact
            .iter()
            .map(|c| c.map(|v| (v + self.color_noise * normal(rng) as f32).clamp(0.0, 1.0)))
            .collect()
    }
}
