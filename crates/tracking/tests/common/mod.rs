//! The textured test scene the tracking tests share.

use glam::{Quat, Vec3};
use splat_core::GaussianInit;

/// Two planes (a wall 2.8 m away and a step at 2.2 m, x > 0.3) of overlapping Gaussians with
/// a procedural texture, 80 × 60 on a 4 cm grid. Centres are jittered ±1 cm in depth (seeded):
/// exactly coplanar overlapping splats change their front-to-back order with the viewing
/// direction (a 3DGS sorting artefact), which shifts the visible texture by up to a splat
/// radius and would bias any view-to-view alignment.
pub fn wall_and_step(seed: u64) -> Vec<GaussianInit> {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut out = Vec::with_capacity(80 * 60);
    for iy in 0..60 {
        for ix in 0..80 {
            let (x, y) = (-1.6 + ix as f32 * 0.04, -1.2 + iy as f32 * 0.04);
            let z = if x > 0.3 { 2.2 } else { 2.8 } + 0.02 * (rng.f32() - 0.5);
            out.push(GaussianInit {
                mean: Vec3::new(x, y, z),
                scale: Vec3::new(0.025, 0.025, 0.005),
                rotation: Quat::IDENTITY,
                opacity: 0.95,
                color: Vec3::new(
                    0.5 + 0.4 * (x * 21.0).sin() * (y * 27.0).cos(),
                    0.5 + 0.4 * (x * 13.0 + y * 17.0).sin(),
                    0.5 + 0.3 * (y * 31.0).sin(),
                ),
            });
        }
    }
    out
}
