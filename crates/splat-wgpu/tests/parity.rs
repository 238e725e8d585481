//! The WGSL kernels: every shader validates with naga, and the GPU projection matches
//! splat-core's on Mesa's lavapipe (or any adapter). A missing adapter fails loudly: CI
//! installs lavapipe (`apt-get install -y mesa-vulkan-drivers`).

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{
    Camera, GaussianCloud, GaussianInit, Intrinsics, Pose, RenderOptions, project_splats,
};
use splat_wgpu::{Gpu, shaders};

#[test]
fn every_shader_validates_with_naga() {
    for (name, src) in shaders::ALL {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    }
}

/// Random Gaussians in front of (and some behind, beside and far from) the camera, with
/// edge cases: huge, tiny, transparent, degenerate rotation, non-finite.
fn cloud(n: usize, seed: u64) -> GaussianCloud {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut c = GaussianCloud::new();
    let mut r = |a: f32, b: f32| a + (b - a) * rng.f32();
    for i in 0..n {
        let mean = Vec3::new(r(-3.0, 3.0), r(-2.0, 2.0), r(-1.0, 8.0));
        let scale = match i % 11 {
            0 => Vec3::splat(r(0.5, 3.0)),
            1 => Vec3::splat(1e-4),
            _ => Vec3::new(r(0.005, 0.2), r(0.005, 0.2), r(0.001, 0.1)),
        };
        let rotation = Quat::from_xyzw(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0));
        c.push(GaussianInit {
            mean,
            scale,
            rotation: if rotation.length() > 0.1 {
                rotation.normalize()
            } else {
                Quat::IDENTITY
            },
            opacity: if i % 13 == 0 { 0.001 } else { r(0.05, 0.99) },
            color: Vec3::new(r(0.0, 1.0), r(0.0, 1.0), r(0.0, 1.0)),
        });
    }
    // Degenerate and non-finite entries must cull on both sides.
    c.rotations[3] = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    c.means[5] = Vec3::new(f32::NAN, 0.0, 2.0);
    c
}

fn camera() -> Camera {
    let k = Intrinsics::try_new(300.0, 310.0, 159.5, 119.5, 320, 240).unwrap();
    let pose = Pose::try_new(
        DQuat::from_rotation_y(0.2) * DQuat::from_rotation_x(-0.1),
        DVec3::new(0.1, -0.05, 0.3),
    )
    .unwrap();
    Camera::from_world_pose(k, pose)
}

#[test]
fn gpu_projection_matches_the_cpu_reference() {
    let gpu = Gpu::new()
        .expect("a wgpu adapter (CI installs lavapipe: apt-get install -y mesa-vulkan-drivers)");
    eprintln!(
        "adapter: {} ({:?}, {:?})",
        gpu.info.name, gpu.info.backend, gpu.info.device_type
    );
    let (cloud, cam, opts) = (cloud(5000, 3), camera(), RenderOptions::default());
    let cpu = project_splats(&cloud, &cam, &opts).unwrap();
    let gpu_out = gpu.project(&cloud, &cam, &opts).unwrap();
    assert_eq!(cpu.len(), gpu_out.len());
    let (mut kept, mut box_off) = (0, 0);
    // Worst relative difference per quantity: centre, conic, opacity/depth/colour.
    let mut worst = [0.0f32; 3];
    for (i, (c, g)) in cpu.iter().zip(&gpu_out).enumerate() {
        match (c, g) {
            (None, None) => {}
            (Some(c), Some(g)) => {
                kept += 1;
                // Relative to the magnitude, with a floor: 1 for centres (pixels, so a centre
                // near 0 px is compared absolutely), 1e-3 otherwise.
                let rel_to = |floor: f32| {
                    move |a: f32, b: f32| (a - b).abs() / a.abs().max(b.abs()).max(floor)
                };
                let groups: [&[(f32, f32)]; 3] = [
                    &[(c.mean[0], g.mean[0]), (c.mean[1], g.mean[1])],
                    &[
                        (c.conic[0], g.conic[0]),
                        (c.conic[1], g.conic[1]),
                        (c.conic[2], g.conic[2]),
                    ],
                    &[
                        (c.opacity, g.opacity),
                        (c.depth, g.depth),
                        (c.color[0], g.color[0]),
                        (c.color[2], g.color[2]),
                    ],
                ];
                for (k, (w, pairs)) in worst.iter_mut().zip(groups).enumerate() {
                    let rel = rel_to(if k == 0 { 1.0 } else { 1e-3 });
                    for (a, b) in pairs {
                        *w = w.max(rel(*a, *b));
                    }
                }
                // Footprint bounds are ceil/floor of real values: a bound may move by one
                // pixel when the value is within rounding of an integer.
                for k in 0..4 {
                    let d = (c.footprint[k] - g.footprint[k]).abs();
                    assert!(
                        d <= 1,
                        "Gaussian {i}: footprint {:?} vs {:?}",
                        c.footprint,
                        g.footprint
                    );
                    box_off += usize::from(d == 1);
                }
            }
            _ => panic!("Gaussian {i}: culled on one side only: cpu {c:?} gpu {g:?}"),
        }
    }
    eprintln!(
        "{kept} kept, worst relative differences (centre, conic, other) {worst:?}, {box_off} footprint bounds off by one"
    );
    assert!(kept > 2000, "{kept} Gaussians kept");
    // f32 on both sides; WGSL allows 2.5 ULP for division and leaves exp/log precision to
    // the implementation (lavapipe's are approximations), amplified through the projection:
    // measured 2.3e-5 (centres), 2.4e-5 (conics), 2.0e-6 (opacity, depth, colour).
    assert!(worst.iter().all(|w| *w < 1e-4), "{worst:?}");
    assert!(box_off < kept / 100, "{box_off} bounds off by one");
}

#[test]
fn an_empty_cloud_and_an_all_offscreen_cloud_project_to_nothing() {
    let gpu = Gpu::new().expect("a wgpu adapter");
    let opts = RenderOptions::default();
    assert!(
        gpu.project(&GaussianCloud::new(), &camera(), &opts)
            .unwrap()
            .is_empty()
    );
    let mut behind = cloud(100, 4);
    behind.means.iter_mut().for_each(|m| m.z = -5.0 - m.z.abs());
    // Behind the camera at its pose: all culled on both sides.
    let cpu = project_splats(
        &behind,
        &Camera::from_world_pose(camera().intrinsics, Pose::IDENTITY),
        &opts,
    )
    .unwrap();
    let g = gpu
        .project(
            &behind,
            &Camera::from_world_pose(camera().intrinsics, Pose::IDENTITY),
            &opts,
        )
        .unwrap();
    assert!(cpu.iter().all(Option::is_none) && g.iter().all(Option::is_none));
    // Rendered, they leave only the background.
    let bg = RenderOptions {
        background: [0.2, 0.4, 0.6],
        ..RenderOptions::default()
    };
    let r = gpu
        .render(
            &behind,
            &Camera::from_world_pose(camera().intrinsics, Pose::IDENTITY),
            &bg,
        )
        .unwrap();
    assert!(r.alpha.as_slice().iter().all(|a| *a == 0.0));
    assert!(r.color.as_slice().iter().all(|c| *c == [0.2, 0.4, 0.6]));
    let e = gpu.render(
        &behind,
        &camera(),
        &RenderOptions {
            top_k: 2,
            ..RenderOptions::default()
        },
    );
    assert!(e.is_err());
}

/// A scene in view: overlapping Gaussians in front of the camera, on a coloured background.
fn scene(n: usize, seed: u64) -> GaussianCloud {
    let mut c = cloud(n, seed);
    for (i, m) in c.means.iter_mut().enumerate() {
        if i % 11 != 0 {
            m.z = 1.0 + m.z.abs() * 0.6;
            m.x *= 0.4 * m.z;
            m.y *= 0.4 * m.z;
        }
    }
    c
}

#[test]
fn gpu_render_matches_the_cpu_reference() {
    let gpu = Gpu::new()
        .expect("a wgpu adapter (CI installs lavapipe: apt-get install -y mesa-vulkan-drivers)");
    let (cloud, cam) = (scene(4000, 8), camera());
    let opts = RenderOptions {
        background: [0.1, 0.2, 0.3],
        ..RenderOptions::default()
    };
    let cpu = splat_core::render(&cloud, &cam, &opts).unwrap();
    let g = gpu.render(&cloud, &cam, &opts).unwrap();
    let diffs = |a: &[f32], b: &[f32]| {
        let mut d: Vec<f32> = a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect();
        d.sort_by(f32::total_cmp);
        (d.iter().sum::<f32>() / d.len() as f32, d[d.len() - 1])
    };
    let flat = |img: &splat_core::RgbImage| {
        img.as_slice()
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<f32>>()
    };
    let (c_mean, c_max) = diffs(&flat(&cpu.color), &flat(&g.color));
    let (a_mean, a_max) = diffs(cpu.alpha.as_slice(), g.alpha.as_slice());
    let (d_mean, d_max) = diffs(cpu.depth.as_slice(), g.depth.as_slice());
    let covered = cpu.alpha.as_slice().iter().filter(|a| **a > 0.5).count();
    eprintln!(
        "covered {covered} px; |Δcolour| mean {c_mean:e} max {c_max:e}; |Δalpha| mean {a_mean:e} max {a_max:e}; |Δdepth| mean {d_mean:e} max {d_max:e}"
    );
    assert!(covered > 10_000, "{covered} covered pixels");
    // Both sides blend in f32 in the same order; splat-core uses a polynomial exp (relative
    // error < 3e-7) and the GPU its own. Measured here: max 3.0e-7 (colour), 6.0e-8 (alpha),
    // 4.5e-8 (depth) — no pixel's stop rule or α_min test flipped.
    assert!(
        c_max < 1e-5 && a_max < 1e-5 && d_max < 1e-5,
        "max differences"
    );
    assert!(
        c_mean < 1e-6 && a_mean < 1e-6 && d_mean < 1e-6,
        "mean differences"
    );
}
