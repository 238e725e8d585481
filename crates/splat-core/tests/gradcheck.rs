//! Central finite differences against the analytic backward pass, for every parameter group
//! and the camera pose.
//!
//! The α cut-off (a jump of 1/255 where a pixel enters a footprint) would swamp a finite
//! difference, so these scenes render with `min_alpha = 1e-7`: the same kernels, with the jump
//! shrunk below the f32 noise floor. Opacities stay below 0.9 (no 0.99 clamp) and there are too
//! few layers for T to reach the 10⁻⁴ stop.
//!
//! Tolerance: |analytic − numeric| ≤ 2·10⁻² · max(|numeric|, scale of the group) per entry,
//! where the group scale is the largest |numeric| of the group; f32 rendering with
//! ε = 10⁻³ leaves about 10⁻³ relative noise.

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{
    Camera, GaussianCloud, GaussianInit, ImageGrads, Intrinsics, Pose, Render, RenderOptions,
    Twist, render,
};

struct Scene {
    cloud: GaussianCloud,
    camera: Camera,
    w_color: Vec<[f32; 3]>,
    w_depth: Vec<f32>,
    w_alpha: Vec<f32>,
}

fn opts() -> RenderOptions<'static> {
    RenderOptions {
        background: [0.2, 0.3, 0.1],
        min_alpha: 1e-7,
        ..RenderOptions::default()
    }
}

fn scene(seed: u64, n: usize) -> Scene {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut u = |a: f32, b: f32| a + (b - a) * rng.f32();
    let (w, h) = (40u32, 30u32);
    let k = Intrinsics::try_new(45.0, 44.0, 19.3, 14.8, w, h).unwrap();
    let mut cloud = GaussianCloud::new();
    for _ in 0..n {
        let z = u(1.5, 3.0);
        cloud.push(GaussianInit {
            mean: Vec3::new(u(-0.6, 0.6) * z / 1.5, u(-0.4, 0.4) * z / 1.5, z),
            scale: Vec3::new(u(0.05, 0.2), u(0.05, 0.2), u(0.05, 0.2)),
            rotation: Quat::from_xyzw(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)) * 1.7,
            opacity: u(0.3, 0.85),
            color: Vec3::new(u(0.1, 0.9), u(0.1, 0.9), u(0.1, 0.9)),
        });
    }
    let world_from_camera = Pose::try_new(
        DQuat::from_scaled_axis(DVec3::new(0.05, -0.08, 0.03)),
        DVec3::new(0.1, -0.05, 0.2),
    )
    .unwrap();
    // The camera moved: means are given in the frame of the identity camera, map them to world.
    for m in &mut cloud.means {
        *m = world_from_camera.transform_point(m.as_dvec3()).as_vec3();
    }
    let npx = (w * h) as usize;
    let mut rng = fastrand::Rng::with_seed(seed ^ 0xabc);
    let mut r = || rng.f32() * 2.0 - 1.0;
    Scene {
        cloud,
        camera: Camera::from_world_pose(k, world_from_camera),
        w_color: (0..npx).map(|_| [r(), r(), r()]).collect(),
        w_depth: (0..npx).map(|_| r() * 0.5).collect(),
        w_alpha: (0..npx).map(|_| r()).collect(),
    }
}

/// L = Σ w_c·C + w_d·D + w_a·A, accumulated in f64.
fn loss(s: &Scene, cloud: &GaussianCloud, camera: &Camera) -> f64 {
    let out = render(cloud, camera, &opts()).unwrap();
    let mut l = 0.0f64;
    for i in 0..s.w_depth.len() {
        let c = out.color.as_slice()[i];
        for ch in 0..3 {
            l += f64::from(s.w_color[i][ch]) * f64::from(c[ch]);
        }
        l += f64::from(s.w_depth[i]) * f64::from(out.depth.as_slice()[i]);
        l += f64::from(s.w_alpha[i]) * f64::from(out.alpha.as_slice()[i]);
    }
    l
}

fn analytic(s: &Scene) -> (Render, splat_core::Gradients) {
    let out = render(&s.cloud, &s.camera, &opts()).unwrap();
    let (w, h) = out.color.size();
    let wc = splat_core::Image::from_vec(w, h, s.w_color.clone()).unwrap();
    let wd = splat_core::Image::from_vec(w, h, s.w_depth.clone()).unwrap();
    let wa = splat_core::Image::from_vec(w, h, s.w_alpha.clone()).unwrap();
    let g = out
        .backward(
            &s.cloud,
            &ImageGrads {
                color: Some(&wc),
                depth: Some(&wd),
                alpha: Some(&wa),
            },
        )
        .unwrap();
    (out, g)
}

/// Compares analytic and numeric derivatives of one group; `perturb(cloud, index, delta)`.
fn check_group(
    s: &Scene,
    name: &str,
    dims: usize,
    eps: f32,
    analytic: impl Fn(usize, usize) -> f32,
    perturb: impl Fn(&mut GaussianCloud, usize, usize, f32),
) {
    let mut numeric = vec![];
    for i in 0..s.cloud.len() {
        for d in 0..dims {
            let mut plus = s.cloud.clone();
            perturb(&mut plus, i, d, eps);
            let mut minus = s.cloud.clone();
            perturb(&mut minus, i, d, -eps);
            let n =
                (loss(s, &plus, &s.camera) - loss(s, &minus, &s.camera)) / (2.0 * f64::from(eps));
            numeric.push((i, d, n));
        }
    }
    let entries: Vec<(String, f64, f64)> = numeric
        .into_iter()
        .map(|(i, d, n)| (format!("{name}[{i}][{d}]"), f64::from(analytic(i, d)), n))
        .collect();
    assert_matches(name, &entries);
}

/// Checks `(label, analytic, numeric)` entries against the tolerance of the module docs.
fn assert_matches(group: &str, entries: &[(String, f64, f64)]) {
    let scale = entries.iter().map(|e| e.2.abs()).fold(0.0, f64::max);
    assert!(
        scale > 1e-3,
        "{group}: gradient vanishes, the check would prove nothing"
    );
    for (label, a, n) in entries {
        let tol = 2e-2 * n.abs().max(0.05 * scale);
        assert!(
            (a - n).abs() <= tol,
            "{label}: analytic {a:.6} vs numeric {n:.6} (tol {tol:.2e})"
        );
    }
}

fn vec3_set(v: &mut Vec3, d: usize, delta: f32) {
    v[d] += delta;
}

#[test]
fn gaussian_parameter_gradients_match_finite_differences() {
    for seed in [1u64, 2, 3] {
        let s = scene(seed, 7);
        let (out, g) = analytic(&s);
        assert!(
            out.stats.visible >= 5,
            "seed {seed}: too few visible Gaussians"
        );
        check_group(
            &s,
            "means",
            3,
            1e-3,
            |i, d| g.means[i][d],
            |c, i, d, e| vec3_set(&mut c.means[i], d, e),
        );
        check_group(
            &s,
            "log_scales",
            3,
            1e-3,
            |i, d| g.log_scales[i][d],
            |c, i, d, e| vec3_set(&mut c.log_scales[i], d, e),
        );
        check_group(
            &s,
            "rotations",
            4,
            1e-3,
            |i, d| g.rotations[i][d],
            |c, i, d, e| {
                let mut q = c.rotations[i].to_array();
                q[d] += e;
                c.rotations[i] = Quat::from_array(q);
            },
        );
        check_group(
            &s,
            "opacity_logits",
            1,
            1e-3,
            |i, _| g.opacity_logits[i],
            |c, i, _, e| c.opacity_logits[i] += e,
        );
        check_group(
            &s,
            "sh_dc",
            3,
            1e-3,
            |i, d| g.sh_dc[i][d],
            |c, i, d, e| vec3_set(&mut c.sh_dc[i], d, e),
        );
    }
}

#[test]
fn pose_gradient_matches_finite_differences() {
    for seed in [4u64, 5] {
        let s = scene(seed, 9);
        let (_, g) = analytic(&s);
        let grad = g.pose.to_array();
        let eps = 1e-4;
        let numeric: Vec<f64> = (0..6)
            .map(|k| {
                let mut xi = [0.0; 6];
                xi[k] = eps;
                let mut plus = s.camera;
                plus.camera_from_world =
                    s.camera.camera_from_world.perturbed(Twist::from_array(xi));
                xi[k] = -eps;
                let mut minus = s.camera;
                minus.camera_from_world =
                    s.camera.camera_from_world.perturbed(Twist::from_array(xi));
                (loss(&s, &s.cloud, &plus) - loss(&s, &s.cloud, &minus)) / (2.0 * eps)
            })
            .collect();
        let entries: Vec<(String, f64, f64)> = (0..6)
            .map(|k| (format!("seed {seed} pose[{k}]"), grad[k], numeric[k]))
            .collect();
        assert_matches("pose", &entries);
    }
}
