//! The seeded synthetic scene of the rasterizer benchmarks (shared by `benches/raster.rs` and
//! `examples/raster_bench.rs`).

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{Camera, GaussianCloud, GaussianInit, Intrinsics, Pose};

/// Mean number of α ≥ 1/255 footprints covering a pixel, by construction.
pub const TARGET_OVERLAP: f32 = 20.0;

/// `n` Gaussians spread uniformly through the frustum between 2 and 6 m, sized so that the
/// expected footprint area times `n` is [`TARGET_OVERLAP`] times the pixel count.
pub fn bench_scene(width: u32, height: u32, n: usize, seed: u64) -> (GaussianCloud, Camera) {
    let f = 0.8 * width as f32;
    let k = Intrinsics::try_new(
        f,
        f,
        0.5 * width as f32 - 0.5,
        0.5 * height as f32 - 0.5,
        width,
        height,
    )
    .expect("valid bench intrinsics");
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut u = |a: f32, b: f32| a + (b - a) * rng.f32();
    // Footprint area of a splat with screen std σ and opacity o: π σ² · 2 ln(255 o);
    // its screen variance is σ_proj² + 0.3 (dilation).
    let area_per_gaussian = TARGET_OVERLAP * (width * height) as f32 / n as f32;
    let mean_r2 = 2.0 * (255.0f32 * 0.6).ln();
    let var_px = (area_per_gaussian / (std::f32::consts::PI * mean_r2) - 0.3).max(0.05);
    let mut cloud = GaussianCloud::new();
    for _ in 0..n {
        let z = u(2.0, 6.0);
        let x = u(-0.5, 0.5) * width as f32 / f * z;
        let y = u(-0.5, 0.5) * height as f32 / f * z;
        let sigma = var_px.sqrt() * z / f;
        let aniso = Vec3::new(u(-0.3, 0.3), u(-0.3, 0.3), u(-0.3, 0.3)).exp();
        cloud.push(GaussianInit {
            mean: Vec3::new(x, y, z),
            scale: sigma * aniso,
            rotation: Quat::from_xyzw(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0))
                .normalize(),
            opacity: u(0.3, 0.9),
            color: Vec3::new(u(0.0, 1.0), u(0.0, 1.0), u(0.0, 1.0)),
        });
    }
    // A camera slightly off the identity, so the pose path is exercised.
    let world_from_camera = Pose::try_new(
        DQuat::from_scaled_axis(DVec3::new(0.01, -0.02, 0.005)),
        DVec3::new(0.02, 0.0, -0.01),
    )
    .expect("valid bench pose");
    for m in &mut cloud.means {
        *m = world_from_camera.transform_point(m.as_dvec3()).as_vec3();
    }
    (cloud, Camera::from_world_pose(k, world_from_camera))
}
