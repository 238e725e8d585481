//! DIS on images with exactly known motion.

#![allow(clippy::unwrap_used)]

use flow::{ConsistencyConfig, Dis, FlowField, OpticalFlow, Preset, forward_backward};
use splat_core::RgbImage;

/// A smooth random texture (sum of random sinusoids), evaluated anywhere.
struct Texture {
    waves: Vec<(f32, f32, f32, f32)>,
}

impl Texture {
    fn new(seed: u64) -> Self {
        let mut rng = fastrand::Rng::with_seed(seed);
        let waves = (0..24)
            .map(|_| {
                let f = 0.02 + 0.25 * rng.f32();
                let a = rng.f32() * std::f32::consts::TAU;
                (f * a.cos(), f * a.sin(), rng.f32() * 6.3, 0.5 + rng.f32())
            })
            .collect();
        Self { waves }
    }

    fn at(&self, x: f32, y: f32) -> f32 {
        let s: f32 = self
            .waves
            .iter()
            .map(|(fx, fy, p, a)| a * (fx * x + fy * y + p).sin())
            .sum();
        (0.5 + 0.04 * s).clamp(0.0, 1.0)
    }

    /// The image whose pixel (x, y) shows the texture at `map(x, y)`.
    fn image(&self, w: u32, h: u32, map: impl Fn(f32, f32) -> (f32, f32)) -> RgbImage {
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = map((i % w) as f32, (i / w) as f32);
                let v = self.at(x, y);
                [v, v, v]
            })
            .collect();
        RgbImage::from_vec(w, h, data).unwrap()
    }
}

/// A → B where B(x) = A(x − t): the flow is t everywhere; only pixels whose target stays in
/// the image are scored.
fn translated(t: [f32; 2]) -> (RgbImage, RgbImage, FlowField, Vec<bool>) {
    let (w, h) = (160u32, 120u32);
    let tex = Texture::new(3);
    let a = tex.image(w, h, |x, y| (x, y));
    let b = tex.image(w, h, |x, y| (x - t[0], y - t[1]));
    let truth = FlowField::from_uv(w, h, vec![t; (w * h) as usize]).unwrap();
    let valid = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32 + t[0], (i / w) as f32 + t[1]);
            x >= 0.0 && y >= 0.0 && x <= (w - 1) as f32 && y <= (h - 1) as f32
        })
        .collect();
    (a, b, truth, valid)
}

#[test]
fn a_subpixel_translation_is_recovered_by_every_preset() {
    let (a, b, truth, valid) = translated([3.3, -1.7]);
    for preset in [
        Preset::UltraFast,
        Preset::Fast,
        Preset::Medium,
        Preset::Accurate,
    ] {
        let f = Dis::new(preset).flow(&a, &b).unwrap();
        let epe = f.endpoint_error(&truth, Some(&valid)).unwrap();
        eprintln!("{preset:?}: EPE {epe}");
        assert!(epe < 0.15, "{preset:?}: EPE {epe}");
    }
}

#[test]
fn a_large_motion_is_found_coarse_to_fine() {
    let (a, b, truth, valid) = translated([14.0, 9.0]);
    let f = Dis::new(Preset::Medium).flow(&a, &b).unwrap();
    let epe = f.endpoint_error(&truth, Some(&valid)).unwrap();
    eprintln!("large: EPE {epe}");
    assert!(epe < 0.3, "EPE {epe}");
}

#[test]
fn a_rotation_and_zoom_is_recovered() {
    let (w, h) = (160u32, 120u32);
    let tex = Texture::new(5);
    let (cx, cy, s, r) = (80.0f32, 60.0f32, 1.04f32, 0.04f32);
    // B(x) = A(M⁻¹ x): pixel p of A moves to M p.
    let forward = |x: f32, y: f32| {
        let (dx, dy) = (x - cx, y - cy);
        (
            cx + s * (r.cos() * dx - r.sin() * dy),
            cy + s * (r.sin() * dx + r.cos() * dy),
        )
    };
    let inverse = |x: f32, y: f32| {
        let (dx, dy) = ((x - cx) / s, (y - cy) / s);
        (
            cx + r.cos() * dx + r.sin() * dy,
            cy - r.sin() * dx + r.cos() * dy,
        )
    };
    let a = tex.image(w, h, |x, y| (x, y));
    let b = tex.image(w, h, inverse);
    let (mut uv, mut valid) = (Vec::new(), Vec::new());
    for i in 0..w * h {
        let (x, y) = ((i % w) as f32, (i / w) as f32);
        let (tx, ty) = forward(x, y);
        uv.push([tx - x, ty - y]);
        valid.push(tx >= 0.0 && ty >= 0.0 && tx <= (w - 1) as f32 && ty <= (h - 1) as f32);
    }
    let truth = FlowField::from_uv(w, h, uv).unwrap();
    let f = Dis::new(Preset::Medium).flow(&a, &b).unwrap();
    let epe = f.endpoint_error(&truth, Some(&valid)).unwrap();
    let zero = FlowField::zeros(w, h)
        .endpoint_error(&truth, Some(&valid))
        .unwrap();
    eprintln!("rotation+zoom: EPE {epe} (zero flow {zero})");
    assert!(epe < 0.1 * zero, "EPE {epe} vs {zero} for zero flow");
}

#[test]
fn occluded_pixels_fail_the_round_trip() {
    let (a, b, _, valid) = translated([6.0, 0.0]);
    let f = forward_backward(
        &Dis::new(Preset::Medium),
        &a,
        &b,
        &ConsistencyConfig::default(),
    )
    .unwrap();
    // The 6 columns that leave the image on the right have no backward match.
    let (w, h) = (f.width(), f.height());
    let mut leaving_kept = 0;
    let mut inside_kept = 0;
    let mut inside = 0;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if valid[i] {
                inside += 1;
                inside_kept += usize::from(f.confidence(x, y) > 0.0);
            } else {
                leaving_kept += usize::from(f.confidence(x, y) > 0.0);
            }
        }
    }
    assert_eq!(leaving_kept, 0);
    assert!(
        inside_kept as f64 > 0.95 * inside as f64,
        "{inside_kept}/{inside}"
    );
}

#[test]
fn mismatched_sizes_are_errors() {
    let a = RgbImage::new(64, 48, [0.5; 3]);
    let b = RgbImage::new(48, 64, [0.5; 3]);
    let e = Dis::default().flow(&a, &b).unwrap_err();
    assert!(e.to_string().contains("images"), "{e}");
    let tiny = RgbImage::new(6, 6, [0.5; 3]);
    assert!(Dis::default().flow(&tiny, &tiny).is_err());
}
