//! Recovering known OpenBody poses: from its own joints with noise, and from the depth of the
//! rendered body.

#![allow(clippy::unwrap_used)]

use glam::DVec3;
use smpl::fit::{FitConfig, Keypoint, fit};
use smpl::{BodyModel, BodyPose, open_body};

/// A seeded random pose: every joint turned up to `max` rad about a random axis.
fn random_pose(seed: u64, max: f64) -> BodyPose {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut v = || {
        let a = DVec3::new(rng.f64() - 0.5, rng.f64() - 0.5, rng.f64() - 0.5).normalize();
        a * max * rng.f64()
    };
    BodyPose {
        betas: Vec::new(),
        body_pose: (0..23).map(|_| v()).collect(),
        global_orient: v(),
        transl: DVec3::new(0.2, -0.1, 3.0),
    }
}

fn gaussian(rng: &mut fastrand::Rng) -> f64 {
    // Box–Muller.
    let (u, v) = (rng.f64().max(1e-12), rng.f64());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Angle (degrees) between corresponding bones (parent → child joint vectors).
fn bone_errors(m: &BodyModel, a: &[DVec3], b: &[DVec3]) -> Vec<f64> {
    (1..m.n_joints())
        .map(|k| {
            let p = m.parents[k].unwrap();
            let (u, v) = (a[k] - a[p], b[k] - b[p]);
            u.angle_between(v).to_degrees()
        })
        .collect()
}

/// Fits three random poses from their 24 joints with `noise` m per axis; returns the worst
/// MPJPE (m), the worst median bone-direction error (°) and the worst root error (m).
fn keypoint_fits(noise: f64) -> (f64, f64, f64) {
    let m = open_body();
    let mut rng = fastrand::Rng::with_seed(5);
    let (mut worst_mpjpe, mut worst_bone, mut worst_root) = (0.0f64, 0.0f64, 0.0f64);
    for seed in 0..3 {
        let truth = random_pose(seed, 0.6);
        let joints = m.pose(&truth).unwrap().joints;
        let keypoints: Vec<Keypoint> = joints
            .iter()
            .enumerate()
            .map(|(j, p)| Keypoint {
                joint: j,
                position: *p
                    + noise
                        * DVec3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)),
                weight: 1.0,
            })
            .collect();
        let init = BodyPose {
            transl: keypoints[0].position,
            ..BodyPose::rest(24)
        };
        let f = fit(&m, &keypoints, &[], &init, None, &FitConfig::default()).unwrap();
        let fitted = m.pose(&f.pose).unwrap().joints;
        let mpjpe = joints
            .iter()
            .zip(&fitted)
            .map(|(a, b)| (*a - *b).length())
            .sum::<f64>()
            / 24.0;
        let mut bones = bone_errors(&m, &joints, &fitted);
        bones.sort_by(f64::total_cmp);
        let root = (f.pose.transl - truth.transl).length();
        eprintln!(
            "noise {noise} seed {seed}: MPJPE {:.2} mm, bone error median {:.2}° max {:.2}°, root {:.2} mm, {} it",
            mpjpe * 1e3,
            bones[bones.len() / 2],
            bones[bones.len() - 1],
            root * 1e3,
            f.iterations
        );
        worst_mpjpe = worst_mpjpe.max(mpjpe);
        worst_bone = worst_bone.max(bones[bones.len() / 2]);
        worst_root = worst_root.max(root);
    }
    (worst_mpjpe, worst_bone, worst_root)
}

#[test]
fn poses_are_recovered_from_exact_3d_keypoints() {
    let (mpjpe, bone, root) = keypoint_fits(0.0);
    assert!(
        mpjpe < 5e-4 && bone < 0.5 && root < 5e-4,
        "{mpjpe} m, {bone}°, {root} m"
    );
}

#[test]
fn poses_are_recovered_from_noisy_3d_keypoints() {
    // 5 mm per axis is 8.7 mm per keypoint: the fit must not do worse than its input, while
    // the rest pose at the right place is off by decimetres.
    let (mpjpe, bone, root) = keypoint_fits(0.005);
    assert!(mpjpe < 0.0087, "MPJPE {mpjpe} m");
    assert!(bone < 4.0, "median bone direction error {bone}°");
    assert!(root < 0.01, "root error {root} m");
}

/// Points of the body surface seen by a pinhole camera at the origin looking along +z
/// (a z-buffer over the triangles, back-projected).
fn depth_points(m: &BodyModel, pose: &BodyPose) -> Vec<DVec3> {
    let v = m.pose(pose).unwrap().vertices;
    let (w, h, f, cx, cy) = (200usize, 240usize, 300.0, 100.0, 120.0);
    let mut depth = vec![f64::INFINITY; w * h];
    let project = |p: DVec3| (f * p.x / p.z + cx, f * p.y / p.z + cy, p.z);
    for tri in &m.faces {
        let [a, b, c] = tri.map(|i| project(v[i as usize]));
        let (x0, x1) = (
            a.0.min(b.0).min(c.0).floor().max(0.0) as usize,
            a.0.max(b.0).max(c.0).ceil().min((w - 1) as f64) as usize,
        );
        let (y0, y1) = (
            a.1.min(b.1).min(c.1).floor().max(0.0) as usize,
            a.1.max(b.1).max(c.1).ceil().min((h - 1) as f64) as usize,
        );
        let area = (b.0 - a.0) * (c.1 - a.1) - (c.0 - a.0) * (b.1 - a.1);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64, y as f64);
                let wa = ((b.0 - px) * (c.1 - py) - (c.0 - px) * (b.1 - py)) / area;
                let wb = ((c.0 - px) * (a.1 - py) - (a.0 - px) * (c.1 - py)) / area;
                let wc = 1.0 - wa - wb;
                if wa >= 0.0 && wb >= 0.0 && wc >= 0.0 {
                    let z = wa * a.2 + wb * b.2 + wc * c.2;
                    let d = &mut depth[y * w + x];
                    *d = d.min(z);
                }
            }
        }
    }
    (0..w * h)
        .filter(|i| depth[*i].is_finite())
        .map(|i| {
            let (x, y, z) = ((i % w) as f64, (i / w) as f64, depth[i]);
            DVec3::new((x - cx) / f * z, (y - cy) / f * z, z)
        })
        .collect()
}

#[test]
fn a_perturbed_pose_is_pulled_onto_the_rendered_depth() {
    let m = open_body();
    // Facing the camera (turned about y), arms lowered a little, one knee bent.
    let mut truth = BodyPose::rest(24);
    truth.global_orient = DVec3::new(std::f64::consts::PI, 0.0, 0.0);
    truth.transl = DVec3::new(0.0, 0.0, 3.0);
    truth.body_pose[15] = DVec3::new(0.0, 0.0, -0.6);
    truth.body_pose[16] = DVec3::new(0.0, 0.0, 0.6);
    truth.body_pose[3] = DVec3::new(0.5, 0.0, 0.0);
    let points = depth_points(&m, &truth);
    assert!(points.len() > 2000, "{} points", points.len());
    // Start 4 cm and ~0.15 rad per joint off.
    let mut init = truth.clone();
    init.transl += DVec3::new(0.04, -0.03, 0.02);
    let noisy = random_pose(9, 0.15);
    for (a, b) in init.body_pose.iter_mut().zip(&noisy.body_pose) {
        *a += *b;
    }
    let cfg = FitConfig {
        iterations: 15,
        point_samples: 400,
        ..FitConfig::default()
    };
    let f = fit(&m, &[], &points, &init, None, &cfg).unwrap();
    let j_truth = m.pose(&truth).unwrap().joints;
    let err = |p: &BodyPose| {
        let j = m.pose(p).unwrap().joints;
        j.iter()
            .zip(&j_truth)
            .map(|(a, b)| (*a - *b).length())
            .sum::<f64>()
            / 24.0
    };
    let (before, after) = (err(&init), err(&f.pose));
    eprintln!(
        "depth fit: MPJPE {:.1} → {:.1} mm, root {:.1} mm, point RMSE {:.1} mm, {} it",
        before * 1e3,
        after * 1e3,
        (f.pose.transl - truth.transl).length() * 1e3,
        f.point_rmse_m.unwrap() * 1e3,
        f.iterations
    );
    // Measured: 63.7 → 4.4 mm, point-to-plane RMSE 2.8 mm.
    assert!(after < 0.15 * before, "MPJPE {before} → {after} m");
    assert!(f.point_rmse_m.unwrap() < 0.005);
}

#[test]
fn bad_fit_inputs_are_errors() {
    let m = open_body();
    let rest = BodyPose::rest(24);
    assert!(fit(&m, &[], &[], &rest, None, &FitConfig::default()).is_err());
    let k = Keypoint {
        joint: 30,
        position: DVec3::ZERO,
        weight: 1.0,
    };
    assert!(fit(&m, &[k], &[], &rest, None, &FitConfig::default()).is_err());
    let nan = Keypoint {
        joint: 0,
        position: DVec3::NAN,
        weight: 1.0,
    };
    assert!(fit(&m, &[nan], &[], &rest, None, &FitConfig::default()).is_err());
}

#[test]
fn temporal_smoothness_holds_the_fit_near_the_previous_pose() {
    let m = open_body();
    let truth = random_pose(3, 0.6);
    let keypoints: Vec<Keypoint> = m
        .pose(&truth)
        .unwrap()
        .joints
        .iter()
        .enumerate()
        .map(|(j, p)| Keypoint {
            joint: j,
            position: *p,
            weight: 1.0,
        })
        .collect();
    let previous = BodyPose {
        transl: truth.transl,
        ..BodyPose::rest(24)
    };
    let norm = |p: &BodyPose| p.body_pose.iter().map(|v| v.length()).sum::<f64>();
    let free = fit(
        &m,
        &keypoints,
        &[],
        &previous,
        Some(&previous),
        &FitConfig::default(),
    )
    .unwrap();
    let held = FitConfig {
        temporal: 10.0,
        ..FitConfig::default()
    };
    let smooth = fit(&m, &keypoints, &[], &previous, Some(&previous), &held).unwrap();
    // Without the term the fit leaves the rest pose; with a strong one it stays near it.
    assert!(
        norm(&smooth.pose) < 0.2 * norm(&free.pose),
        "{} vs {}",
        norm(&smooth.pose),
        norm(&free.pose)
    );
}
