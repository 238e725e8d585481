//! Local-map claims on a rendered scene.

#![allow(clippy::unwrap_used)]

use glam::{Quat, Vec3};
use mapping_bg::{LocalMap, MappingConfig};
use splat_core::{
    Camera, CpuRasterizer, Frame, GaussianCloud, GaussianInit, Intrinsics, Pose, RenderOptions,
    render,
};

fn frame() -> Frame {
    let mut rng = fastrand::Rng::with_seed(5);
    let mut c = GaussianCloud::new();
    for iy in 0..40 {
        for ix in 0..50 {
            let (x, y) = (-1.0 + ix as f32 * 0.04, -0.8 + iy as f32 * 0.04);
            c.push(GaussianInit {
                mean: Vec3::new(x, y, 2.0 + 0.02 * rng.f32()),
                scale: Vec3::new(0.025, 0.025, 0.005),
                rotation: Quat::IDENTITY,
                opacity: 0.95,
                color: Vec3::new(
                    0.5 + 0.4 * (x * 9.0).sin(),
                    0.5 + 0.4 * (y * 7.0).cos(),
                    0.5,
                ),
            });
        }
    }
    let k = Intrinsics::try_new(100.0, 100.0, 39.5, 29.5, 80, 60).unwrap();
    let out = render(
        &c,
        &Camera::from_world_pose(k, Pose::IDENTITY),
        &RenderOptions::default(),
    )
    .unwrap();
    Frame::try_new(0.0, out.color.clone(), out.normalized_depth(0.5), k).unwrap()
}

#[test]
fn optimisation_lowers_the_loss_and_explains_the_keyframe() {
    let f = frame();
    let cfg = MappingConfig {
        iterations: 30,
        ..MappingConfig::default()
    };
    let mut map = LocalMap::new(3, f.clone(), Pose::IDENTITY, &cfg);
    assert!(map.cloud.local_map_ids.iter().all(|&id| id == 3));
    let first = map
        .optimize(
            &mut CpuRasterizer,
            &MappingConfig {
                iterations: 1,
                ..cfg
            },
        )
        .unwrap();
    let later = map.optimize(&mut CpuRasterizer, &cfg).unwrap();
    assert!(later < 0.7 * first, "loss {first} → {later}");
    let mask = map
        .new_observation_mask(&mut CpuRasterizer, &f, &Pose::IDENTITY, &cfg)
        .unwrap();
    let unexplained = mask.as_slice().iter().filter(|m| **m).count();
    assert!(
        unexplained * 10 < mask.as_slice().len(),
        "{unexplained} new-observation pixels"
    );
}

#[test]
fn an_empty_map_sees_everything_as_new() {
    let f = frame();
    let cfg = MappingConfig::default();
    let mut map = LocalMap::new(0, f.clone(), Pose::IDENTITY, &cfg);
    map.cloud = GaussianCloud::new();
    let mask = map
        .new_observation_mask(&mut CpuRasterizer, &f, &Pose::IDENTITY, &cfg)
        .unwrap();
    let valid = f.depth.as_slice().iter().filter(|d| **d > 0.0).count();
    assert_eq!(mask.as_slice().iter().filter(|m| **m).count(), valid);
}

#[test]
fn local_maps_split_only_when_enabled() {
    let f = frame();
    let far = Pose {
        translation: glam::DVec3::new(1.0, 0.0, 0.0),
        ..Pose::IDENTITY
    };
    let off = MappingConfig::default();
    let map = LocalMap::new(0, f, Pose::IDENTITY, &off);
    assert!(!map.needs_new_map(&far, &off));
    let on = MappingConfig {
        split_local_maps: true,
        ..off
    };
    assert!(map.needs_new_map(&far, &on));
    assert!(!map.needs_new_map(&Pose::IDENTITY, &on));
}
