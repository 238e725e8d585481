//! Motion segmentation of rigid items on a synthetic sequence with exact ground truth
//! (the `synthetic` crate, moving_box): camera poses, depth, item masks and flow.

#![allow(clippy::unwrap_used)]

mod common;

use common::synthetic;
use perception::motion::{MotionConfig, moving_pixels, segment_items};
use perception::{PrecomputedMasks, iou, union};
use splat_core::{Image, Mask};
use synthetic::ScenePreset;

#[test]
fn moving_items_are_found_from_flow_that_disagrees_with_the_camera_motion() {
    let (dir, seq) = synthetic(ScenePreset::MovingBox, 12, (320, 240), "motion");
    let gt = seq.groundtruth.clone().unwrap();
    let masks = PrecomputedMasks::open(&dir.join("masks")).unwrap();
    let k = seq.camera.intrinsics;
    let (mut ious_exact, mut ious_motion_only, mut ious_dis) = (Vec::new(), Vec::new(), Vec::new());
    // Items found in the previous frame, carried along its flow (exact, or DIS) into this one.
    let (mut tracked, mut tracked_dis): (Vec<Mask>, Vec<Mask>) = (Vec::new(), Vec::new());
    let dis = flow::Dis::new(flow::Preset::Medium);
    for i in 0..seq.len() - 1 {
        let f0 = seq.frame(i).unwrap();
        let t = f0.timestamp_s;
        let items = masks.instances(t, 1e-3).unwrap();
        let f1 = seq.frame(i + 1).unwrap();
        let truth = union(items.iter().map(|m| &m.mask), k.width, k.height).unwrap();
        // flow/<t>.flo is the exact flow to the next frame; camera t+1 from camera t.
        let exact = flow::flo::read_flo(&dir.join(format!("flow/{t:.6}.flo"))).unwrap();
        let next_from_this = gt.poses[i + 1].inverse() * gt.poses[i];
        let cfg = MotionConfig::default();
        let found =
            segment_items(&exact, &f0.depth, &k, &next_from_this, None, &tracked, &cfg).unwrap();
        let alone = segment_items(&exact, &f0.depth, &k, &next_from_this, None, &[], &cfg).unwrap();
        let estimated = flow::OpticalFlow::flow(&dis, &f0.rgb, &f1.rgb).unwrap();
        let found_dis = segment_items(
            &estimated,
            &f0.depth,
            &k,
            &next_from_this,
            None,
            &tracked_dis,
            &cfg,
        )
        .unwrap();
        let carry = |found: &[perception::Instance], f: &flow::FlowField| -> Vec<Mask> {
            found
                .iter()
                .map(|m| perception::warp_mask(&m.mask, f).unwrap())
                .collect()
        };
        tracked = carry(&found, &exact);
        tracked_dis = carry(&found_dis, &estimated);
        if perception::area(&truth) < 200 {
            continue;
        }
        let score = |found: &[perception::Instance]| {
            iou(
                &union(found.iter().map(|m| &m.mask), k.width, k.height).unwrap(),
                &truth,
            )
            .unwrap()
        };
        ious_exact.push(score(&found));
        ious_motion_only.push(score(&alone));
        ious_dis.push(score(&found_dis));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!(
        "moving_box, {} frame pairs: item IoU with exact flow {:.3} (min {:.3}; without carrying tracked items {:.3}, min {:.3}), with DIS flow {:.3} (min {:.3})",
        ious_exact.len(),
        mean(&ious_exact),
        ious_exact.iter().copied().fold(1.0, f64::min),
        mean(&ious_motion_only),
        ious_motion_only.iter().copied().fold(1.0, f64::min),
        mean(&ious_dis),
        ious_dis.iter().copied().fold(1.0, f64::min)
    );
    assert!(ious_exact.len() >= 5);
    // Measured: 0.977 with exact flow (0.768 without carrying tracked items: the box slows
    // below the 2 px residual), 0.746 with DIS medium flow.
    assert!(mean(&ious_exact) > 0.9, "exact flow: {ious_exact:?}");
    assert!(mean(&ious_dis) > 0.6, "DIS flow: {ious_dis:?}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_static_scene_under_camera_motion_has_no_moving_pixels() {
    let (dir, seq) = synthetic(ScenePreset::StaticRoom, 6, (320, 240), "static");
    let gt = seq.groundtruth.clone().unwrap();
    let k = seq.camera.intrinsics;
    for i in 0..seq.len() - 1 {
        let f0 = seq.frame(i).unwrap();
        let exact =
            flow::flo::read_flo(&dir.join(format!("flow/{:.6}.flo", f0.timestamp_s))).unwrap();
        let next_from_this = gt.poses[i + 1].inverse() * gt.poses[i];
        let m = moving_pixels(
            &exact,
            &f0.depth,
            &k,
            &next_from_this,
            None,
            &MotionConfig::default(),
        )
        .unwrap();
        let frac = perception::area(&m) as f64 / (k.width * k.height) as f64;
        eprintln!("static_room frame {i}: {:.4} % moving", 100.0 * frac);
        assert!(frac < 0.005, "frame {i}: {frac}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn mismatched_inputs_are_errors() {
    let k = splat_core::Intrinsics::try_new(100.0, 100.0, 31.5, 23.5, 64, 48).unwrap();
    let depth = Image::new(64, 48, 1.0f32);
    let flow_small = flow::FlowField::zeros(32, 24);
    let pose = splat_core::Pose::IDENTITY;
    let cfg = MotionConfig::default();
    assert!(moving_pixels(&flow_small, &depth, &k, &pose, None, &cfg).is_err());
    let f = flow::FlowField::zeros(64, 48);
    let bad_depth = Image::new(10, 10, 1.0f32);
    assert!(moving_pixels(&f, &bad_depth, &k, &pose, None, &cfg).is_err());
    let bad_mask = Image::new(10, 10, false);
    assert!(moving_pixels(&f, &depth, &k, &pose, Some(&bad_mask), &cfg).is_err());
    // Zero flow under zero motion: nothing moves.
    let m = moving_pixels(&f, &depth, &k, &pose, None, &cfg).unwrap();
    assert_eq!(perception::area(&m), 0);
}
