//! Stage-1 tracking recovers a known camera motion on a rendered textured scene.

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3};
use splat_core::{
    Camera, CpuRasterizer, Frame, GaussianCloud, Intrinsics, Pose, RenderOptions, Twist, render,
};
use tracking::{CameraTracker, TrackingConfig};

mod common;

/// The shared wall and step (`common::wall_and_step`).
fn scene() -> GaussianCloud {
    let mut c = GaussianCloud::new();
    for g in common::wall_and_step(3) {
        c.push(g);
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

/// The solver judges a trial step after a rejected one by `cost_split` alone; its accepted
/// steps are those of a solver that linearises every trial only if that cost, count and inlier
/// count are the linearisation's, bit for bit, the foreground objects' split included.
#[test]
fn the_cost_alone_is_the_linearisations_cost_bit_for_bit() {
    use splat_core::{Image, gaussians::NO_TAG};
    use tracking::{LevelPair, PhotometricDepthTerm, ResidualTerm, pyramid};

    let cloud = scene();
    let k = Intrinsics::try_new(200.0, 200.0, 79.5, 59.5, 160, 120).unwrap();
    let level = |pose: Pose| {
        let f = observe(&cloud, k, pose);
        pyramid::build(pyramid::luminance(&f.rgb), f.depth, k, 1).remove(0)
    };
    let model = level(Pose::IDENTITY);
    let observed =
        level(Pose::try_new(DQuat::from_rotation_y(0.01), DVec3::new(0.02, 0.0, 0.03)).unwrap());
    // The right half of the model view is foreground object 0.
    let mut labels = Image::new(160, 120, NO_TAG);
    for y in 0..120 {
        for x in 80..160 {
            *labels.get_mut(x, y) = 0;
        }
    }
    let pair = LevelPair {
        observed: &observed,
        model: &model,
        objects: Some(&labels),
    };
    let term = PhotometricDepthTerm::default();
    let camera =
        Pose::try_new(DQuat::from_rotation_x(0.004), DVec3::new(-0.01, 0.005, 0.0)).unwrap();
    let object = Pose::try_new(DQuat::from_rotation_z(0.01), DVec3::new(0.0, 0.01, -0.02)).unwrap();
    let full = term.linearize_split(&pair, &camera, &[object]);
    let cost = term.cost_split(&pair, &camera, &[object]);
    assert_eq!(full.len(), 2);
    assert_eq!(cost.len(), 2);
    for (f, c) in full.iter().zip(&cost) {
        assert!(f.count > 1000, "{} residuals", f.count);
        assert_eq!(f.cost.to_bits(), c.cost.to_bits());
        assert_eq!((f.count, f.inliers), (c.count, c.inliers));
        assert!(
            f.inliers < f.count,
            "some residuals beyond the Huber threshold"
        );
    }
}
