//! Stage-1 tracking recovers a known camera motion on a rendered textured scene.

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{
    Camera, CpuRasterizer, Frame, GaussianCloud, GaussianInit, Intrinsics, Pose, RenderOptions,
    Twist, render,
};
use tracking::{CameraTracker, TrackingConfig};

/// Two planes (a wall and a step) of overlapping Gaussians with a procedural texture.
/// Centres are jittered ±1 cm in depth: exactly coplanar overlapping splats change their
/// front-to-back order with the viewing direction (a 3DGS sorting artefact), which shifts
/// the visible texture by up to a splat radius and would bias any view-to-view alignment.
fn scene() -> GaussianCloud {
    let mut rng = fastrand::Rng::with_seed(3);
    let mut c = GaussianCloud::new();
    for iy in 0..60 {
        for ix in 0..80 {
            let (x, y) = (-1.6 + ix as f32 * 0.04, -1.2 + iy as f32 * 0.04);
            let z = if x > 0.3 { 2.2 } else { 2.8 } + 0.02 * (rng.f32() - 0.5);
            c.push(GaussianInit {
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
    c
}

fn observe(cloud: &GaussianCloud, k: Intrinsics, world_from_camera: Pose) -> Frame {
    let out = render(
        cloud,
        &Camera::from_world_pose(k, world_from_camera),
        &RenderOptions::default(),
    )
    .unwrap();
    Frame::try_new(0.0, out.color.clone(), out.normalized_depth(0.5), k).unwrap()
}

#[test]
fn recovers_a_perturbed_pose() {
    let cloud = scene();
    let k = Intrinsics::try_new(200.0, 200.0, 79.5, 59.5, 160, 120).unwrap();
    let truth = Pose::try_new(DQuat::from_rotation_y(0.02), DVec3::new(0.05, -0.02, 0.1)).unwrap();
    let frame = observe(&cloud, k, truth);
    let start = truth.perturbed(Twist::from_array([0.02, -0.015, 0.03, 0.01, -0.015, 0.008]));
    let mut tracker = CameraTracker::new(TrackingConfig::default());
    let r = tracker
        .track(&mut CpuRasterizer, &cloud, &frame, start)
        .unwrap();
    assert!(r.ok, "{:?}", r.alignment);
    let err = r.pose.inverse() * truth;
    let (t_err, r_err) = (err.translation.length(), err.angle_rad().to_degrees());
    let before = start.inverse() * truth;
    assert!(
        t_err < 2e-3 && r_err < 0.1,
        "error {t_err} m, {r_err}° (start {} m, {}°) after {} iterations",
        before.translation.length(),
        before.angle_rad().to_degrees(),
        r.alignment.iterations
    );
}

#[test]
fn constant_velocity_extrapolates_the_last_motion() {
    let mut t = CameraTracker::new(TrackingConfig::default());
    assert!(t.predict().is_none());
    let a = Pose::IDENTITY;
    let b = Pose::exp(Twist::from_array([0.1, 0.0, 0.0, 0.0, 0.05, 0.0]));
    t.accept(a);
    t.accept(b);
    let c = t.predict().unwrap();
    let want = b * (a.inverse() * b);
    assert!((c.translation - want.translation).length() < 1e-12);
}

#[test]
fn adam_through_the_renderer_reduces_the_pose_error() {
    let cloud = scene();
    let k = Intrinsics::try_new(200.0, 200.0, 79.5, 59.5, 160, 120).unwrap();
    let truth = Pose::try_new(DQuat::from_rotation_y(0.02), DVec3::new(0.05, -0.02, 0.1)).unwrap();
    let frame = observe(&cloud, k, truth);
    let start = truth.perturbed(Twist::from_array([0.02, -0.01, 0.02, 0.0, 0.01, 0.0]));
    let cfg = tracking::AdamPoseConfig {
        iterations: 80,
        ..tracking::AdamPoseConfig::default()
    };
    let (pose, _) =
        tracking::adam_localize(&mut CpuRasterizer, &cloud, &frame, start, &cfg).unwrap();
    let before = (start.inverse() * truth).translation.length();
    let after = (pose.inverse() * truth).translation.length();
    assert!(after < 0.5 * before, "translation error {before} → {after}");
}
