//! Neighbouring-local-map alignment (eq. 12) on rendered data.

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3, Quat, Vec3};
use mapping_bg::{
    LocalMap, LoopClosureConfig, MapAlignConfig, MappingConfig, align_neighbours, delta_gradient,
    detect_loop, transform_cloud,
};
use splat_core::{
    Camera, CpuRasterizer, Frame, GaussianCloud, GaussianInit, Image, ImageGrads, Intrinsics, Pose,
    RenderOptions, Twist, render,
};

/// A room corner (three textured planes), so ICP is constrained in every direction.
fn scene() -> GaussianCloud {
    let mut rng = fastrand::Rng::with_seed(9);
    let mut c = GaussianCloud::new();
    let mut add = |p: Vec3| {
        let j = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * 0.02;
        c.push(GaussianInit {
            mean: p + j,
            scale: Vec3::splat(0.03),
            rotation: Quat::IDENTITY,
            opacity: 0.95,
            color: Vec3::new(
                0.5 + 0.4 * (p.x * 9.0 + p.z * 4.0).sin(),
                0.5 + 0.4 * (p.y * 7.0).cos(),
                0.5 + 0.3 * (p.z * 11.0).sin(),
            ),
        });
    };
    for i in 0..40 {
        for j in 0..30 {
            let (a, b) = (i as f32 * 0.05, j as f32 * 0.05);
            add(Vec3::new(-1.0 + a, -0.75 + b, 2.5)); // back wall
            add(Vec3::new(-1.0, -0.75 + b, 0.5 + a)); // left wall
            add(Vec3::new(-1.0 + a, 0.75, 0.5 + b)); // floor
        }
    }
    c
}

/// Mean displacement of the scene's points under `t` (a pose's translation alone depends on
/// where the world origin is).
fn displacement(cloud: &GaussianCloud, t: &Pose) -> f64 {
    let moved = cloud
        .means
        .iter()
        .map(|m| (t.transform_point(m.as_dvec3()) - m.as_dvec3()).length());
    moved.sum::<f64>() / cloud.len() as f64
}

fn frame(cloud: &GaussianCloud, pose: Pose) -> Frame {
    let k = Intrinsics::try_new(90.0, 90.0, 59.5, 44.5, 120, 90).unwrap();
    let out = render(
        cloud,
        &Camera::from_world_pose(k, pose),
        &RenderOptions::default(),
    )
    .unwrap();
    Frame::try_new(0.0, out.color.clone(), out.normalized_depth(0.5), k).unwrap()
}

#[test]
fn delta_gradient_matches_finite_differences() {
    let cloud = scene();
    let k = Intrinsics::try_new(90.0, 90.0, 59.5, 44.5, 120, 90).unwrap();
    let c = Pose::try_new(DQuat::from_rotation_y(0.3), DVec3::new(0.3, -0.1, 0.2)).unwrap();
    let delta = Pose::exp(Twist::from_array([0.01, 0.02, -0.01, 0.01, -0.02, 0.005]));
    let w = Image::from_vec(
        120,
        90,
        (0..120 * 90)
            .map(|i| [((i % 7) as f32 - 3.0) * 0.1, 0.2, -0.1])
            .collect(),
    )
    .unwrap();
    let loss = |d: Pose| {
        let out = render(
            &cloud,
            &Camera {
                intrinsics: k,
                camera_from_world: c * d,
            },
            &RenderOptions {
                min_alpha: 1e-7,
                ..RenderOptions::default()
            },
        )
        .unwrap();
        out.color
            .as_slice()
            .iter()
            .zip(w.as_slice())
            .map(|(a, b)| (0..3).map(|ch| f64::from(a[ch] * b[ch])).sum::<f64>())
            .sum::<f64>()
    };
    let out = render(
        &cloud,
        &Camera {
            intrinsics: k,
            camera_from_world: c * delta,
        },
        &RenderOptions {
            min_alpha: 1e-7,
            ..RenderOptions::default()
        },
    )
    .unwrap();
    let g = out
        .backward(
            &cloud,
            &ImageGrads {
                color: Some(&w),
                ..ImageGrads::default()
            },
        )
        .unwrap();
    let analytic = delta_gradient(&c, g.pose).to_array();
    let eps = 1e-4;
    let numeric: Vec<f64> = (0..6)
        .map(|i| {
            let mut e = [0.0; 6];
            e[i] = eps;
            let plus = loss(Pose::exp(Twist::from_array(e)) * delta);
            e[i] = -eps;
            let minus = loss(Pose::exp(Twist::from_array(e)) * delta);
            (plus - minus) / (2.0 * eps)
        })
        .collect();
    let scale = numeric.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for i in 0..6 {
        assert!(
            (analytic[i] - numeric[i]).abs() < 2e-2 * numeric[i].abs().max(0.05 * scale),
            "η[{i}]: {} vs {}",
            analytic[i],
            numeric[i]
        );
    }
}

#[test]
fn a_misplaced_neighbour_map_is_pulled_back() {
    let cloud = scene();
    let cfg = MappingConfig {
        iterations: 10,
        ..MappingConfig::default()
    };
    let p0 = Pose::IDENTITY;
    let p1 = Pose::try_new(DQuat::from_rotation_y(0.1), DVec3::new(0.1, 0.0, 0.05)).unwrap();
    let mut reference = LocalMap::new(0, frame(&cloud, p0), p0, &cfg);
    reference
        .add_keyframe(&mut CpuRasterizer, frame(&cloud, p1), p1, &cfg)
        .unwrap();
    reference.optimize(&mut CpuRasterizer, &cfg).unwrap();
    // Map n+1 built from a drifted pose: everything it holds is off by `err`.
    let err = Pose::exp(Twist::from_array([0.03, -0.02, 0.02, 0.01, 0.015, -0.01]));
    let mut moving = LocalMap::new(1, frame(&cloud, p1), p1, &cfg);
    moving.optimize(&mut CpuRasterizer, &cfg).unwrap();
    transform_cloud(&mut moving.cloud, &err);
    let delta = align_neighbours(
        &mut CpuRasterizer,
        &reference,
        &moving,
        &MapAlignConfig::default(),
    )
    .unwrap();
    let residual = delta * err;
    let (before, after) = (displacement(&cloud, &err), displacement(&cloud, &residual));
    assert!(
        after < 0.25 * before,
        "mean point displacement {before} m → {after} m"
    );
}

#[test]
fn icp_alone_reduces_the_misplacement() {
    let cloud = scene();
    let cfg = MappingConfig::default();
    let p1 = Pose::try_new(DQuat::from_rotation_y(0.1), DVec3::new(0.1, 0.0, 0.05)).unwrap();
    let reference = LocalMap::new(0, frame(&cloud, Pose::IDENTITY), Pose::IDENTITY, &cfg);
    let err = Pose::exp(Twist::from_array([0.03, -0.02, 0.02, 0.01, 0.015, -0.01]));
    let mut moving = LocalMap::new(1, frame(&cloud, p1), p1, &cfg);
    transform_cloud(&mut moving.cloud, &err);
    let icp_only = MapAlignConfig {
        icp_iterations: 10,
        appearance_iterations: 0,
        alternations: 1,
        ..MapAlignConfig::default()
    };
    let residual =
        align_neighbours(&mut CpuRasterizer, &reference, &moving, &icp_only).unwrap() * err;
    let (before, after) = (displacement(&cloud, &err), displacement(&cloud, &residual));
    // Point-to-plane measured 7.4 cm → 0.17 cm here (point-to-point managed 5.2 cm).
    assert!(after < 0.1 * before, "ICP: {before} m → {after} m");
}

/// Four local maps along an arc around the corner; the last two were built from drifted poses
/// (the drift `err` per map after the second).
fn drifting_maps(err: &Pose) -> (Vec<LocalMap>, Vec<Pose>) {
    let cfg = MappingConfig::default();
    let truth: Vec<Pose> = (0..4)
        .map(|i| {
            let a = f64::from(i);
            Pose::try_new(
                DQuat::from_rotation_y(0.06 * a),
                DVec3::new(0.08 * a, 0.0, 0.03 * a),
            )
            .unwrap()
        })
        .collect();
    let mut drift = Pose::IDENTITY;
    let mut maps = Vec::new();
    for (i, p) in truth.iter().enumerate() {
        if i >= 2 {
            drift = *err * drift;
        }
        maps.push(LocalMap::new(
            i as u32,
            frame(&scene(), *p),
            drift * *p,
            &cfg,
        ));
    }
    (maps, truth)
}

#[test]
fn a_loop_to_an_older_map_corrects_the_drifted_ones() {
    let cloud = scene();
    let err = Pose::exp(Twist::from_array([0.02, 0.0, -0.015, 0.0, 0.01, 0.005]));
    let (maps, truth) = drifting_maps(&err);
    let lc = detect_loop(
        &mut CpuRasterizer,
        &maps,
        3,
        &LoopClosureConfig::default(),
        &MapAlignConfig::default(),
    )
    .unwrap()
    .expect("the newest map overlaps the first two");
    assert!(lc.reference <= 1, "{lc:?}");
    // Each corrected anchor against the truth, as the mean misplacement of the scene.
    for (i, c) in lc.corrections.iter().enumerate() {
        let j = lc.reference + 1 + i;
        let anchor = maps[j].keyframes[0].pose;
        let before = displacement(&cloud, &(anchor * truth[j].inverse()));
        let after = displacement(&cloud, &(*c * anchor * truth[j].inverse()));
        // Measured: map 2 3.9 → 1.0 cm, map 3 7.7 → 1.8 cm.
        if j >= 2 {
            assert!(after < 0.5 * before, "map {j}: {before} m → {after} m");
        }
    }
}

#[test]
fn maps_that_do_not_overlap_close_no_loop() {
    let err = Pose::exp(Twist::from_array([0.02, 0.0, -0.015, 0.0, 0.01, 0.005]));
    let (mut maps, _) = drifting_maps(&err);
    maps[3].transform(&Pose::exp(Twist::from_array([
        3.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ])));
    let cfg = LoopClosureConfig::default();
    assert_eq!(
        detect_loop(
            &mut CpuRasterizer,
            &maps,
            3,
            &cfg,
            &MapAlignConfig::default()
        )
        .unwrap(),
        None
    );
    // Neighbours are never loop candidates: map 1 is map 2's neighbour, map 0 is fine.
    assert_eq!(
        detect_loop(
            &mut CpuRasterizer,
            &maps[..2],
            1,
            &cfg,
            &MapAlignConfig::default()
        )
        .unwrap(),
        None
    );
}
