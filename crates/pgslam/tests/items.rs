//! Rigid items in the pipeline (`[items]`): a moving box is found, mapped and followed, its
//! trajectory written to `objects/<id>.txt`; offline flow that is missing is an error. Humans
//! (`[humans]`): a walking person is mapped and written to `humans/<id>.*`.

#![allow(clippy::unwrap_used)]

use std::ops::ControlFlow;
use std::path::PathBuf;

use datasets::{Sequence, Trajectory};
use eval::{AlignmentMode, Association, AteOptions, item_error, pose_alignment};
use pgslam::{Pipeline, PipelineConfig, PrecomputedFlow, RunOptions};

mod common;

/// A synthetic `moving_box` sequence (seed 7, 640×480, processed at half resolution as by
/// default) of `frames` frames, opened.
fn moving_box(frames: usize, name: &str) -> (PathBuf, Sequence) {
    common::synthetic_sequence(synthetic::ScenePreset::MovingBox, frames, (640, 480), name)
}

fn items_on() -> PipelineConfig {
    let mut cfg = PipelineConfig::default();
    cfg.perception.network = false;
    cfg.items.enabled = true;
    cfg
}

/// The reference trajectory of item `id` in a synthetic `objects.txt`.
fn reference_item(dir: &std::path::Path, id: u32) -> Trajectory {
    let text = std::fs::read_to_string(dir.join("objects.txt")).unwrap();
    let mut t = Trajectory::default();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<f64> = line
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        if f[1] as u32 == id {
            let rotation = glam::DQuat::from_xyzw(f[5], f[6], f[7], f[8]);
            let translation = glam::DVec3::new(f[2], f[3], f[4]);
            t.push(
                f[0],
                splat_core::Pose {
                    rotation,
                    translation,
                },
            );
        }
    }
    t
}

#[test]
fn a_moving_box_is_followed_and_written_to_objects() {
    let (dir, seq) = moving_box(40, "items-box");
    let out = dir.join("run");
    let pipeline = Pipeline::new(items_on())
        .unwrap()
        .with_precomputed_flow(PrecomputedFlow::open(&dir.join("flow")).unwrap());
    let opts = RunOptions {
        results: Some(out.clone()),
        ..RunOptions::default()
    };
    let run = pgslam::run(pipeline, &seq, &opts, &mut |_| ControlFlow::Continue(())).unwrap();
    assert!(run.summary.items >= 1, "{} items", run.summary.items);
    assert!(run.summary.stage_ms.items > 0.0);
    let per_frame = run
        .summary
        .stage_ms_per_frame
        .expect("frames were processed");
    assert!(per_frame.items > 0.0 && per_frame.items < run.summary.stage_ms.items);
    let opts = AteOptions {
        alignment: AlignmentMode::Se3,
        association: Association::Nearest,
        max_difference_s: 0.01,
        offset_s: 0.0,
    };
    let camera = pose_alignment(
        seq.groundtruth.as_ref().unwrap(),
        &run.pipeline.trajectory().clone(),
        &opts,
    )
    .unwrap();
    // Both items (the box, reference 1, and the ball, reference 2) are followed over the
    // sequence; each written trajectory is scored against the reference it follows best.
    assert_eq!(
        run.pipeline.items().len(),
        2,
        "one item each, no spurious ones"
    );
    for item in run.pipeline.items() {
        let written = Trajectory::read_tum(&out.join(format!("objects/{}.txt", item.id))).unwrap();
        assert_eq!(written.len(), item.trajectory.len());
        assert!(out.join(format!("objects/{}.ply", item.id)).is_file());
        let (reference, e) = [1, 2]
            .map(|r| {
                (
                    r,
                    item_error(&reference_item(&dir, r), &written, &camera, &opts).unwrap(),
                )
            })
            .into_iter()
            .min_by(|a, b| a.1.translation_rmse_m.total_cmp(&b.1.translation_rmse_m))
            .unwrap();
        eprintln!(
            "moving_box, 40 frames, exact flow: item {} ~ reference {reference} over {} frames: {:.2} cm, {:.2}°",
            item.id,
            e.pairs,
            100.0 * e.translation_rmse_m,
            e.rotation_rmse_deg
        );
        assert!(e.pairs >= 30, "{e:?}");
        assert!(
            e.translation_rmse_m < 0.02 && e.rotation_rmse_deg < 2.0,
            "{e:?}"
        );
    }
    // Background + items at a time, from the estimated camera then: the box's pixels look
    // like the box, which the background alone (where it is masked) cannot show.
    let i = 30;
    let frame = seq.frames().nth(i).unwrap().unwrap().downscaled(2);
    let t = frame.timestamp_s;
    let pose = run.pipeline.trajectory().poses[i];
    let camera = splat_core::Camera::from_world_pose(frame.intrinsics, pose);
    let box_mask = box_pixels(&dir, t, frame.intrinsics.width, frame.intrinsics.height);
    let mut raster = splat_core::CpuRasterizer;
    let mut psnr = |cloud: &splat_core::GaussianCloud| {
        let out = splat_core::Rasterizer::render(&mut raster, cloud, &camera, &Default::default())
            .unwrap();
        eval::psnr(&out.color, &frame.rgb, Some(&box_mask)).unwrap()
    };
    let (with, without) = (
        psnr(&run.pipeline.scene_at(t).unwrap()),
        psnr(&run.pipeline.background()),
    );
    eprintln!("box pixels at t = {t:.3}: {with:.1} dB with the items, {without:.1} dB without");
    assert!(with > without + 5.0, "{with} vs {without} dB");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The box's pixels (instance 1) of the synthetic mask at `t`, at `w × h` (nearest).
fn box_pixels(dir: &std::path::Path, t: f64, w: u32, h: u32) -> splat_core::Mask {
    let ids = image::open(dir.join(format!("masks/{t:.6}.png")))
        .unwrap()
        .to_luma8();
    let (sx, sy) = (ids.width() / w, ids.height() / h);
    let data = (0..w * h)
        .map(|k| ids.get_pixel((k % w) * sx, (k / w) * sy).0[0] == 1)
        .collect();
    splat_core::Image::from_vec(w, h, data).unwrap()
}

#[test]
fn missing_offline_flow_is_an_error_naming_the_file() {
    let (dir, seq) = moving_box(3, "items-noflow");
    let empty = dir.join("no-flow");
    std::fs::create_dir_all(&empty).unwrap();
    let mut p = Pipeline::new(items_on())
        .unwrap()
        .with_precomputed_flow(PrecomputedFlow::open(&empty).unwrap());
    let mut frames = seq.frames();
    p.process(frames.next().unwrap().unwrap()).unwrap();
    // The second frame needs the flow from the first.
    let e = p
        .process(frames.next().unwrap().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no-flow") && e.contains(".flo"), "{e}");
    assert!(PrecomputedFlow::open(&dir.join("absent")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The person of precomputed masks moves unlike the camera's flow, limb by limb: motion
/// segmentation must leave them out, or their parts are born as rigid items.
#[test]
fn a_person_of_the_precomputed_masks_is_never_a_rigid_item() {
    let (dir, seq) = common::walking_human(60, "person-no-item");
    let mut cfg = items_on();
    cfg.resolution = pgslam::Resolution::Full;
    let mut pipeline = Pipeline::new(cfg)
        .unwrap()
        .with_precomputed_masks(perception::PrecomputedMasks::open(&dir.join("masks")).unwrap())
        .with_precomputed_flow(PrecomputedFlow::open(&dir.join("flow")).unwrap());
    for f in seq.frames() {
        pipeline.process(f.unwrap()).unwrap();
    }
    // walking_human has no rigid item.
    assert_eq!(pipeline.items().len(), 0, "items born from the walker");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_walking_person_becomes_a_human_and_is_written_to_humans() {
    let (dir, seq) = common::walking_human(100, "humans");
    let mut cfg = PipelineConfig::default();
    cfg.perception.network = false;
    cfg.humans.enabled = true;
    cfg.resolution = pgslam::Resolution::Full;
    let pipeline = Pipeline::new(cfg)
        .unwrap()
        .with_precomputed_masks(perception::PrecomputedMasks::open(&dir.join("masks")).unwrap());
    let out = dir.join("run");
    let opts = RunOptions {
        results: Some(out.clone()),
        ..RunOptions::default()
    };
    let run = pgslam::run(pipeline, &seq, &opts, &mut |_| ControlFlow::Continue(())).unwrap();
    let humans = run.pipeline.humans().humans();
    // The masks' person is instance 1 (walking_human has no items).
    assert_eq!(humans.len(), 1, "one person, one human");
    let h = &humans[0];
    assert_eq!(h.id, 1);
    assert!(h.states.len() >= 20, "{} states", h.states.len());
    let summary = run.summary.humans.as_ref().unwrap();
    assert_eq!((summary.count, summary.states), (1, h.states.len()));
    assert!(summary.ms_per_human_frame > 0.0 && summary.mlp.is_some());
    // humans/1.txt: the root per state, TUM format; humans/1.jsonl: one state per line.
    let written = Trajectory::read_tum(&out.join("humans/1.txt")).unwrap();
    assert_eq!(written.len(), h.states.len());
    let lines = std::fs::read_to_string(out.join("humans/1.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(lines.lines().next().unwrap()).unwrap();
    assert_eq!(first["body_pose"].as_array().unwrap().len(), 23);
    assert_eq!(lines.lines().count(), h.states.len());
    assert!(out.join("humans/1.ply").is_file());
    // The root is where the person is: the written pelvis, put into the synthetic world with
    // the true first camera, against the generator's root joint.
    let truth = Trajectory::read_tum(&dir.join("humans.txt")).unwrap();
    let camera0 = seq.groundtruth.as_ref().unwrap().poses[0];
    let mut sq = Vec::new();
    for (t, p) in written.timestamps.iter().zip(&written.poses) {
        let k = truth
            .timestamps
            .iter()
            .position(|s| (s - t).abs() < 1e-3)
            .unwrap();
        sq.push(
            (camera0.transform_point(p.translation) - truth.poses[k].translation).length_squared(),
        );
    }
    let rmse = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
    eprintln!(
        "walking_human 100 frames: human root error {:.1} cm",
        100.0 * rmse
    );
    // Measured 2026-12-17: see docs/humans.md. A body fitted to the wrong place (another
    // surface, the floor) is metres off.
    assert!(rmse < 0.25, "root RMSE {rmse} m");
    // The renderable scene holds the human at its times, and not before it was born.
    let t = h.states.last().unwrap().t;
    let cloud = run.pipeline.scene_humans_at(t).unwrap();
    assert_eq!(cloud.len(), h.gaussian_count());
    assert!(cloud.object_ids.iter().all(|&o| o == 1));
    assert!(
        run.pipeline
            .scene_humans_at(h.states[0].t - 1.0)
            .unwrap()
            .is_empty()
    );
    // The saved run (checkpoint.bin at the end) gives the same foreground (`pgslam render
    // --ply`).
    let saved = pgslam::SavedRun::open(&out, None).unwrap();
    assert_eq!(saved.foreground_at(t).unwrap().len(), h.gaussian_count());
    std::fs::remove_dir_all(&dir).unwrap();
}
