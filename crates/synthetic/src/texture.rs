//! Solid procedural textures: multi-octave value noise in object space, mapped onto a
//! two-colour palette with a little veining, so every surface has non-repetitive photometric
//! detail for tracking.

use glam::DVec3;

/// A seeded solid texture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidTexture {
    /// Noise seed.
    pub seed: u64,
    /// Features per metre of the coarsest octave.
    pub frequency: f64,
    /// Colours at noise 0 and 1.
    pub palette: [[f32; 3]; 2],
}

/// A hash of a lattice point to [0, 1).
fn lattice(x: i64, y: i64, z: i64, seed: u64) -> f64 {
    let mut h = seed ^ 0x9E37_79B9_7F4A_7C15;
    for v in [x, y, z] {
        h ^= v as u64;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 31;
    }
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Trilinear value noise with smoothstep fade.
fn value_noise(p: DVec3, seed: u64) -> f64 {
    let f = p.floor();
    let t = p - f;
    let s = t * t * (DVec3::splat(3.0) - 2.0 * t);
    let (x, y, z) = (f.x as i64, f.y as i64, f.z as i64);
    let mut v = 0.0;
    for (dx, wx) in [(0, 1.0 - s.x), (1, s.x)] {
        for (dy, wy) in [(0, 1.0 - s.y), (1, s.y)] {
            for (dz, wz) in [(0, 1.0 - s.z), (1, s.z)] {
                v += wx * wy * wz * lattice(x + dx, y + dy, z + dz, seed);
            }
        }
    }
    v
}

impl SolidTexture {
    /// Albedo at an object-space point.
    pub fn albedo(&self, p: DVec3) -> [f32; 3] {
        let mut n = 0.0;
        let mut amp = 0.5;
        let mut q = p * self.frequency;
        for octave in 0..5 {
            n += amp * value_noise(q, self.seed.wrapping_add(octave));
            amp *= 0.5;
            q *= 2.03;
        }
        // Veins: thin dark lines where a second noise crosses 0.5.
        let vein = (value_noise(p * self.frequency * 0.7, self.seed ^ 0xABCD) - 0.5).abs();
        let t = (n / 0.97).clamp(0.0, 1.0) as f32;
        let dark = if vein < 0.02 { 0.6 } else { 1.0 };
        std::array::from_fn(|c| {
            (self.palette[0][c] + (self.palette[1][c] - self.palette[0][c]) * t) * dark
        })
    }
}
