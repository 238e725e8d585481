//! The real networks (committed ONNX files: MoveNet, MediaPipe) through ONNX Runtime: quiet on
//! real TUM frames without people, finding the people of the real Bonn slice, masks and root positions against synthetic ground truth. `#[ignore]`d
//! unless run with a runtime (`ORT_DYLIB_PATH` or `cargo xtask setup`); `.ci/run` runs them.

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::time::Instant;

mod common;

use common::synthetic;
use datasets::{OpenOptions, Sequence};
use perception::centernet::{self, CenterNet, box_iou};
use perception::landmarks::crop_for_landmarks;
use perception::{PersonConfig, PersonDetector, PrecomputedMasks, iou, union};
use synthetic::ScenePreset;

fn detector() -> PersonDetector {
    PersonDetector::load_default(PersonConfig::default()).unwrap()
}

/// A sequence of `PGSLAM_DATA`.
fn real(name: &str) -> Sequence {
    let data = std::env::var("PGSLAM_DATA").expect("PGSLAM_DATA");
    Sequence::open(&PathBuf::from(data).join(name), &OpenOptions::default()).unwrap()
}

#[test]
fn a_missing_model_is_an_error_naming_the_file() {
    let dir = std::env::temp_dir().join("perception-no-models-here");
    let e = PersonDetector::load(
        &dir,
        &dir.join("libonnxruntime.so"),
        PersonConfig::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("movenet_multipose.onnx") && e.contains("not found"),
        "{e}"
    );
}

/// fr1_rpy head240 is not free of people throughout: a man sits behind the monitor, his head
/// and shoulders in view in frames 145–178 and 226–239 (CenterNet finds him there at scores
/// 0.45–0.74, MoveNet does not; checked by eye). Frames 0–144 have no one.
const FR1_PERSON_FREE: std::ops::Range<usize> = 0..145;
/// … and frames where he is in view.
const FR1_SEATED_PERSON: std::ops::Range<usize> = 150..175;

#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup) and PGSLAM_DATA"]
fn the_person_detector_stays_quiet_on_real_frames_without_people() {
    let (seq, det) = (real("tum/rgbd_dataset_freiburg1_rpy_head240"), detector());
    let (mut accepted, mut frames_with_fp, mut n, mut ms) = (0.0, 0, 0, 0.0);
    let mut best_rejected = 0.0f32;
    for i in FR1_PERSON_FREE.step_by(6) {
        let f = seq.frame(i).unwrap();
        let t = Instant::now();
        let d = det.detect(&f.rgb, Some((&f.depth, &f.intrinsics))).unwrap();
        ms += t.elapsed().as_secs_f64() * 1e3;
        let px = f64::from(f.rgb.width() * f.rgb.height());
        let area: usize = d.persons.iter().map(|p| p.instance.area()).sum();
        accepted += area as f64 / px;
        frames_with_fp += usize::from(area > 0);
        best_rejected = d
            .rejected
            .iter()
            .map(|(p, _)| p.score)
            .fold(best_rejected, f32::max);
        n += 1;
    }
    let accepted = accepted / n as f64;
    eprintln!(
        "fr1_rpy, {n} frames: person masks on {:.3} % of the pixels ({frames_with_fp} frames \
         with a false person); best rejected detector score {best_rejected:.2}; {:.0} ms per frame",
        100.0 * accepted,
        ms / n as f64
    );
    // The target for person-free frames is < 1 % on average.
    assert!(accepted < 0.01, "false-positive area {accepted}");
    assert!(frames_with_fp * 10 <= n, "{frames_with_fp} of {n} frames");
}

#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup) and PGSLAM_DATA"]
fn the_person_detector_finds_the_people_of_the_bonn_crowd_slice() {
    let (seq, det) = (real("bonn/rgbd_bonn_crowd_200-449"), detector());
    // From frame 60 on, people are in view (the slice's README; checked on the frames).
    let (mut with_person, mut n, mut fraction) = (0, 0, 0.0);
    for i in (60..seq.len()).step_by(10) {
        let f = seq.frame(i).unwrap();
        let d = det.detect(&f.rgb, Some((&f.depth, &f.intrinsics))).unwrap();
        let area: usize = d.persons.iter().map(|p| p.instance.area()).sum();
        fraction += area as f64 / f64::from(f.rgb.width() * f.rgb.height());
        with_person += usize::from(!d.persons.is_empty());
        n += 1;
    }
    eprintln!(
        "bonn crowd: a person found in {with_person} of {n} frames, masks on {:.1} % of the pixels",
        100.0 * fraction / n as f64
    );
    assert!(with_person * 10 >= n * 8, "{with_person} of {n}");
}

#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup)"]
fn a_missing_centernet_is_an_error_naming_it_and_loads_with_it_off() {
    // A models root with every model but CenterNet.
    let root = std::env::temp_dir().join(format!("perception-no-centernet-{}", std::process::id()));
    for sub in ["mediapipe", "human-models"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
    }
    for file in [
        perception::MULTIPOSE,
        perception::SELFIE_SEGMENTATION,
        perception::POSE_LANDMARK,
    ] {
        std::fs::copy(perception::models_dir().join(file), root.join(file)).unwrap();
    }
    let runtime = ort_env::runtime_from_env().unwrap();
    let e = PersonDetector::load(&root, &runtime, PersonConfig::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("centernet.onnx") && e.contains("not found"),
        "{e}"
    );
    let off = PersonConfig {
        centernet: false,
        ..PersonConfig::default()
    };
    assert!(PersonDetector::load(&root, &runtime, off).is_ok());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup) and PGSLAM_DATA"]
fn the_man_seated_behind_the_fr1_monitor_is_found() {
    let (seq, det) = (real("tum/rgbd_dataset_freiburg1_rpy_head240"), detector());
    let (mut found, mut n) = (0, 0);
    for i in FR1_SEATED_PERSON.step_by(3) {
        let f = seq.frame(i).unwrap();
        let d = det.detect(&f.rgb, Some((&f.depth, &f.intrinsics))).unwrap();
        found += usize::from(!d.persons.is_empty());
        n += 1;
    }
    eprintln!("fr1_rpy: the seated man found in {found} of {n} frames");
    assert!(found * 10 >= n * 8, "{found} of {n}");
}

/// CenterNet's people join MoveNet's (`PersonConfig::centernet`): on the Bonn slice they add
/// people MoveNet misses, and every frame from 60 on has one.
#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup) and PGSLAM_DATA"]
fn centernet_adds_the_people_movenet_misses_on_the_bonn_crowd_slice() {
    let seq = real("bonn/rgbd_bonn_crowd_200-449");
    let both = detector();
    assert!(both.config.centernet, "on by default");
    let movenet = PersonDetector::load_default(PersonConfig {
        centernet: false,
        ..PersonConfig::default()
    })
    .unwrap();
    let (mut people, mut frames, mut n) = ([0usize; 2], [0usize; 2], 0);
    for i in (60..seq.len()).step_by(10) {
        let f = seq.frame(i).unwrap();
        for (k, det) in [&movenet, &both].into_iter().enumerate() {
            let d = det.detect(&f.rgb, Some((&f.depth, &f.intrinsics))).unwrap();
            people[k] += d.persons.len();
            frames[k] += usize::from(!d.persons.is_empty());
        }
        n += 1;
    }
    eprintln!(
        "bonn crowd, {n} frames: MoveNet {} people in {} frames; with CenterNet {} in {}",
        people[0], frames[0], people[1], frames[1]
    );
    assert_eq!(frames[1], n, "a person in every frame with CenterNet");
    assert!(
        people[1] >= people[0] + n / 4,
        "CenterNet adds people: {people:?}"
    );
}

/// CenterNet's input size is free (`models/human-models/free_input_size.py`). At the default
/// long side it finds the people it finds at 512 on the pipeline's half-resolution frames,
/// where it finds them; a side off the backbone's stride is refused.
#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup) and PGSLAM_DATA"]
fn centernet_finds_the_same_people_at_its_smaller_default_input() {
    let seq = real("bonn/rgbd_bonn_crowd_200-449");
    let (model, runtime) = (
        perception::models_dir().join(perception::CENTERNET),
        ort_env::runtime_from_env().unwrap(),
    );
    let e = CenterNet::load(&model, &runtime, 300)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("300") && e.contains("multiple of 32"), "{e}");
    let cfg = PersonConfig::default();
    let small = CenterNet::load(&model, &runtime, cfg.centernet_long_side).unwrap();
    let large = CenterNet::load(&model, &runtime, 512).unwrap();
    let people = |net: &CenterNet, f: &splat_core::Frame| -> Vec<[f32; 4]> {
        let found = net.detect(&f.rgb).unwrap();
        found
            .into_iter()
            .filter(|b| b.class == centernet::PERSON && b.score >= cfg.centernet_min_score)
            .map(|b| b.bbox)
            .collect()
    };
    let (mut at_large, mut at_small, mut matched, mut overlap) = (0, 0, 0, 0.0);
    for i in (60..seq.len()).step_by(10) {
        let f = seq.frame(i).unwrap().downscaled(2);
        let (l, s) = (people(&large, &f), people(&small, &f));
        for b in &l {
            let best = s.iter().map(|c| box_iou(*b, *c)).fold(0.0f32, f32::max);
            if best >= 0.5 {
                matched += 1;
                overlap += best;
            }
        }
        (at_large, at_small) = (at_large + l.len(), at_small + s.len());
    }
    eprintln!(
        "bonn crowd: CenterNet at 512 {at_large} people, at {} {at_small}; {matched} matched, \
         mean IoU {:.3}",
        cfg.centernet_long_side,
        overlap / matched.max(1) as f32
    );
    assert!(at_large >= 20, "{at_large} people at 512");
    assert!(matched * 10 >= at_large * 9, "{matched} of {at_large}");
    assert!(
        at_small * 10 <= at_large * 11,
        "{at_small} against {at_large}"
    );
    assert!(overlap / matched as f32 >= 0.8);
}

#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup)"]
fn person_masks_match_the_synthetic_ground_truth() {
    let det = detector();
    for (preset, name) in [
        (ScenePreset::PersonTracking, "person_tracking"),
        (ScenePreset::Crowd, "crowd"),
        (ScenePreset::WalkingHuman, "walking_human"),
    ] {
        let (dir, seq) = synthetic(preset, 24, (640, 480), name);
        let masks = PrecomputedMasks::open(&dir.join("masks")).unwrap();
        let (mut ious, mut ms) = (Vec::new(), 0.0);
        for i in (0..seq.len()).step_by(3) {
            let f = seq.frame(i).unwrap();
            let (w, h) = f.rgb.size();
            let gt = masks.instances(f.timestamp_s, 1e-3).unwrap();
            let persons = gt.iter().filter(|m| m.class == perception::Class::Person);
            let truth = union(persons.map(|m| &m.mask), w, h).unwrap();
            if perception::area(&truth) < 1000 {
                continue;
            }
            let t = Instant::now();
            let d = det.detect(&f.rgb, Some((&f.depth, &f.intrinsics))).unwrap();
            ms += t.elapsed().as_secs_f64() * 1e3;
            let got = union(d.persons.iter().map(|p| &p.instance.mask), w, h).unwrap();
            ious.push(iou(&got, &truth).unwrap());
        }
        let mean = ious.iter().sum::<f64>() / ious.len().max(1) as f64;
        eprintln!(
            "{name}: person-mask IoU over {} frames: mean {mean:.3}, per frame {:?}; {:.0} ms per frame",
            ious.len(),
            ious.iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect::<Vec<_>>(),
            ms / ious.len().max(1) as f64
        );
        // person_tracking (one person, near) is the case the networks are built for; the others
        // (small, distant synthetic people) are reported, not bounded. Measured with the
        // detector-first masks: median 0.84, two frames of 8 missed (MoveNet scores the
        // synthetic body 0.40 there, below the threshold chosen on real frames). The
        // selfie-first masks this replaced scored 0.92 here but found no one seen from behind
        // on the real Bonn frames.
        if preset == ScenePreset::PersonTracking {
            let mut sorted = ious.clone();
            sorted.sort_by(f64::total_cmp);
            let missed = ious.iter().filter(|v| **v < 0.5).count();
            assert!(
                ious.len() >= 6 && sorted[sorted.len() / 2] > 0.8,
                "{name}: {ious:?}"
            );
            assert!(missed * 4 <= ious.len(), "{name}: {ious:?}");
        }
        std::fs::remove_dir_all(dir).ok();
    }
}

#[test]
#[ignore = "needs ONNX Runtime (ORT_DYLIB_PATH or cargo xtask setup)"]
fn the_landmark_root_lands_on_the_synthetic_root_joint_and_follows_it() {
    let det = detector();
    let (dir, seq) = synthetic(ScenePreset::PersonTracking, 24, (640, 480), "root");
    let (gt, humans) = (
        seq.groundtruth.clone().unwrap(),
        datasets::Trajectory::read_tum(&dir.join("humans.txt")).unwrap(),
    );
    let k = seq.camera.intrinsics;
    let (mut from_mask, mut from_previous) = (Vec::new(), Vec::new());
    let (mut previous, mut lost) = (None, 0);
    for i in 0..seq.len() {
        let f = seq.frame(i).unwrap();
        // The root joint, projected: the 2D point the paper's real-scale rule uses.
        let root_cam = gt.poses[i]
            .inverse()
            .transform_point(humans.poses[i].translation);
        let truth = k.project(root_cam.as_vec3());
        let d = det.detect(&f.rgb, Some((&f.depth, &f.intrinsics))).unwrap();
        let err = |r: [f32; 2]| (r[0] - truth.x).hypot(r[1] - truth.y);
        if let Some(p) = d.persons.first() {
            from_mask.push(err(p.landmarks.as_ref().unwrap().root_2d()));
        }
        // The crop taken from the previous frame's landmarks instead of this frame's mask;
        // when that loses the person, the mask's crop starts it again (as a tracker would).
        let from_mask_crop = d
            .persons
            .first()
            .and_then(|p| crop_for_landmarks(p.landmarks.as_ref()?, k.width, k.height));
        previous = match previous {
            Some(crop) => {
                let lm = det.landmarker().detect(&f.rgb, crop).unwrap();
                if lm.pose_presence >= 0.5 {
                    from_previous.push(err(lm.root_2d()));
                    crop_for_landmarks(&lm, k.width, k.height)
                } else {
                    lost += 1;
                    from_mask_crop
                }
            }
            None => from_mask_crop,
        };
    }
    let median = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let (n1, n2) = (from_mask.len(), from_previous.len());
    let (m1, m2) = (median(&mut from_mask), median(&mut from_previous));
    eprintln!(
        "person_tracking: root 2D error, crop from the mask: median {m1:.1} px over {n1} frames; \
         crop from the previous landmarks: median {m2:.1} px over {n2} frames ({lost} lost)"
    );
    // The synthetic body's proportions are not a real person's: the BlazePose hip midpoint
    // and the model's root joint differ by a body-dependent offset. Measured: 11.4 and 11.7 px,
    // one frame lost (no person found by either crop there).
    assert!(n1 >= 20 && n2 >= 18 && lost <= 2, "{n1} {n2} {lost}");
    assert!(m1 < 20.0 && m2 < 20.0, "{m1} {m2}");
    std::fs::remove_dir_all(dir).ok();
}
