//! Criterion bench of the body fit as a human map's update runs it: OpenBody onto the vertices
//! of the half of a posed body that faces the camera, from the previous frame's pose, 10
//! Levenberg–Marquardt iterations on 500 of those points (an update's defaults).
//! `cargo bench -p smpl --bench fit`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use smpl::fit::{FitConfig, fit};
use smpl::{BodyPose, open_body};

fn update_fit(c: &mut Criterion) {
    let model = open_body();
    let mut truth = BodyPose::rest(model.n_joints());
    truth.global_orient = DVec3::new(std::f64::consts::PI, 0.0, 0.0);
    truth.transl = DVec3::new(0.1, 0.2, 2.5);
    truth.body_pose[15] = DVec3::new(0.0, 0.0, -1.0);
    truth.body_pose[16] = DVec3::new(0.0, 0.0, 1.0);
    truth.body_pose[3] = DVec3::new(0.6, 0.0, 0.0);
    let posed = model.pose(&truth).expect("a valid pose");
    // The half facing the camera, as depth sees it.
    let points: Vec<DVec3> = posed
        .vertices
        .iter()
        .filter(|v| v.z < truth.transl.z)
        .copied()
        .collect();
    let mut previous = truth.clone();
    previous.transl += DVec3::new(0.03, -0.02, 0.04);
    previous.body_pose[3] = DVec3::new(0.4, 0.1, 0.0);
    let cfg = FitConfig {
        iterations: 10,
        pose_prior: 1e-3,
        temporal: 1e-2,
        point_samples: 500,
        ..FitConfig::default()
    };
    c.bench_function("fit/update_10_iterations_500_points", |b| {
        b.iter(|| fit(&model, &[], &points, &previous, Some(&previous), &cfg).expect("fits"))
    });
}

criterion_group!(benches, update_fit);
criterion_main!(benches);
