//! End-to-end runs of the pipeline: the built-in demo, and the real TUM frames
//! (`PGSLAM_DATA`).

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use datasets::{FrameSource, OpenOptions, Sequence};
use eval::{AlignmentMode, Association, AteOptions, Delta, RpeComponent, RpeOptions, ate, rpe};
use glam::{DQuat, DVec3};
use pgslam::{Pipeline, PipelineConfig};
use splat_core::Pose;
use synthetic::DemoRoom;

mod common;
use common::{synthetic_sequence, walking_human};

/// The defaults without the person detector: the synthetic scenes test the pipeline's own
/// logic and the network-free masks, with no ONNX Runtime needed; the detector runs in the
/// data-gated tests on real frames (and MoveNet scores the synthetic bodies below its
/// threshold anyway).
fn no_network() -> PipelineConfig {
    let mut cfg = PipelineConfig::default();
    cfg.perception.network = false;
    cfg
}

/// A sequence of `PGSLAM_DATA`.
fn real(name: &str) -> Sequence {
    let data = std::env::var("PGSLAM_DATA").expect("PGSLAM_DATA");
    Sequence::open(&PathBuf::from(data).join(name), &OpenOptions::default()).unwrap()
}

fn evo_ate() -> AteOptions {
    // evo_ape tum GT EST -a --t_max_diff 0.02
    AteOptions {
        alignment: AlignmentMode::Se3,
        association: Association::Nearest,
        max_difference_s: 0.02,
        offset_s: 0.0,
    }
}

#[test]
fn the_demo_is_tracked_to_centimetres() {
    let demo = DemoRoom::new(45);
    let mut p = Pipeline::new(no_network()).unwrap();
    for i in 0..demo.len() {
        let r = p.process(demo.frame(i).unwrap()).unwrap();
        assert!(r.tracked, "frame {i} lost");
    }
    let a = ate(&demo.groundtruth, p.trajectory(), &evo_ate()).unwrap();
    // The demo camera sweeps ~0.3 m: a tracker that stands still scores > 10 cm.
    assert!(a.stats.rmse < 0.03, "demo ATE {} m", a.stats.rmse);
    assert!(p.background().len() > 1000);
}

#[test]
fn unknown_config_keys_are_errors() {
    let dir = std::env::temp_dir().join(format!("pgslam-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("c.toml");
    std::fs::write(&f, "keyframe_every = 3\n[mapping]\niterations = 4\n").unwrap();
    let c = PipelineConfig::from_toml_file(&f).unwrap();
    assert_eq!((c.keyframe_every, c.mapping.iterations), (3, 4));
    assert_eq!(c.tracking, PipelineConfig::default().tracking);
    std::fs::write(&f, "[mapping]\niteratons = 4\n").unwrap();
    let e = PipelineConfig::from_toml_file(&f).unwrap_err().to_string();
    assert!(e.contains("c.toml") && e.contains("iteratons"), "{e}");
    // The resolved config round-trips.
    let back: PipelineConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
}

/// First 60 frames of fr1_rpy at half resolution. Measured here: ATE 4.6 cm, rotational RPE
/// 0.54°/frame. A tracker that stands still scores 4.4 cm ATE on this span (the translation is
/// small; rpy is rotation) but 2.1°/frame RPE, and a diverging one far more on both: the RPE
/// bound is what a broken tracker cannot pass.
#[test]
#[ignore = "needs PGSLAM_DATA"]
fn tracks_the_first_60_real_tum_frames() {
    let seq = real("tum/rgbd_dataset_freiburg1_rpy_head240");
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    for f in seq.frames().take(60) {
        p.process(f.unwrap()).unwrap();
    }
    let gt = seq.groundtruth.as_ref().unwrap();
    let a = ate(gt, p.trajectory(), &evo_ate()).unwrap();
    let r = rpe(
        gt,
        p.trajectory(),
        &RpeOptions {
            delta: Delta::Frames(1),
            component: RpeComponent::RotationDeg,
            max_difference_s: 0.02,
            ..RpeOptions::default()
        },
    )
    .unwrap();
    assert_eq!(a.stats.pairs, 60);
    assert!(a.stats.rmse < 0.06, "ATE {} m", a.stats.rmse);
    assert!(r.mean < 1.0, "rotational RPE {}°/frame", r.mean);
}

#[test]
fn split_local_maps_are_aligned_and_keep_the_demo_tracked() {
    let demo = DemoRoom::new(60);
    let mut cfg = no_network();
    cfg.mapping.split_local_maps = true;
    cfg.mapping.new_map_translation_m = 0.1;
    let mut p = Pipeline::new(cfg).unwrap();
    for i in 0..demo.len() {
        p.process(demo.frame(i).unwrap()).unwrap();
    }
    assert!(
        p.local_maps().count() >= 3,
        "{} local maps",
        p.local_maps().count()
    );
    let ids: std::collections::BTreeSet<u32> = p.background().local_map_ids.into_iter().collect();
    assert_eq!(ids.len(), p.local_maps().count());
    let a = ate(&demo.groundtruth, p.trajectory(), &evo_ate()).unwrap();
    assert!(
        a.stats.rmse < 0.03,
        "demo ATE with split maps {} m",
        a.stats.rmse
    );
}

/// A circle of radius 0.25 m in the x–z plane, walked twice, looking at the back wall while
/// panning with the motion: the second lap revisits the first lap's local maps.
fn two_laps(frames: usize) -> Vec<Pose> {
    (0..frames)
        .map(|i| {
            let a = i as f64 / frames as f64 * 2.0 * std::f64::consts::TAU;
            Pose {
                rotation: DQuat::from_rotation_y(0.2 * a.sin()),
                translation: DVec3::new(0.25 * a.sin(), -0.1, 0.5 - 0.25 * a.cos()),
            }
        })
        .collect()
}

#[test]
fn revisiting_an_old_local_map_closes_a_loop() {
    let demo = DemoRoom::along(two_laps(120));
    let run = |loop_closure: bool| {
        let mut cfg = no_network();
        cfg.mapping.split_local_maps = true;
        cfg.mapping.new_map_translation_m = 0.15;
        cfg.mapping.loop_closure.enabled = loop_closure;
        let mut p = Pipeline::new(cfg).unwrap();
        for i in 0..demo.len() {
            p.process(demo.frame(i).unwrap()).unwrap();
        }
        let a = ate(&demo.groundtruth, p.trajectory(), &evo_ate()).unwrap();
        (p, a.stats.rmse)
    };
    let (with, ate_with) = run(true);
    let (without, ate_without) = run(false);
    assert!(without.loops().is_empty());
    let loops = with.loops();
    assert!(
        !loops.is_empty(),
        "no loop in {} maps",
        with.local_maps().count()
    );
    for l in loops {
        let newest = l.reference + l.corrections.len();
        assert!(newest >= l.reference + 2, "{l:?}");
        assert!(l.fit >= 0.5, "{l:?}");
    }
    // Measured: 10 loops over 13 maps; ATE 1.83 cm with loop closure, 2.25 cm without.
    assert!(
        ate_with < ate_without,
        "ATE {ate_with} m with loop closure, {ate_without} m without"
    );
    assert!(ate_with < 0.03, "ATE {ate_with} m");
}

#[test]
fn the_flow_constraint_tracks_the_demo() {
    let mut cfg = no_network();
    cfg.tracking.flow_constraint = true;
    flow_constraint_tracks_the_demo(cfg);
}

#[test]
fn stage_two_with_the_flow_constraint_tracks_the_demo() {
    let mut cfg = no_network();
    cfg.tracking.flow_constraint = true;
    cfg.tracking.stage_two = true;
    flow_constraint_tracks_the_demo(cfg);
}

fn flow_constraint_tracks_the_demo(cfg: PipelineConfig) {
    let demo = DemoRoom::new(30);
    let stage_two = cfg.tracking.stage_two;
    let mut p = Pipeline::new(cfg).unwrap();
    for i in 0..demo.len() {
        let report = p.process(demo.frame(i).unwrap()).unwrap();
        assert!(report.tracked, "frame {i}");
        // On this static room stage 2 keeps its pose, close to stage 1's, on every frame
        // after the first.
        match report.stage_two {
            Some(s) => {
                assert!(stage_two, "frame {i}: stage 2 ran while off");
                assert_eq!(s.outcome, tracking::StageTwoOutcome::Kept, "frame {i}");
                assert!(s.correction_m < 0.01, "frame {i}: {s:?}");
            }
            None => assert!(!stage_two || i == 0, "frame {i}: no stage 2"),
        }
    }
    assert!(p.times.flow_ms > 0.0, "the flow ran");
    let a = ate(demo.groundtruth().unwrap(), p.trajectory(), &evo_ate()).unwrap();
    assert!(a.stats.rmse < 0.02, "ATE {} m", a.stats.rmse);
}

/// Something in the first frame that is gone from the second (a person who stood still at
/// the start, as on Bonn): the map holds it, and the second frame sees the wall behind it.
/// Those pixels see through the map: left out like the dynamic ones but not counted among
/// them, and the ghost test clears the map there.
#[test]
fn a_ghost_in_the_map_is_seen_through_not_called_dynamic() {
    let demo = DemoRoom::new(12);
    let mut p = Pipeline::new(no_network()).unwrap();
    let mut first = demo.frame(0).unwrap();
    let (w, h) = first.depth.size();
    let panel = |x: u32, y: u32| (w / 4..3 * w / 4).contains(&x) && (h / 4..3 * h / 4).contains(&y);
    for y in 0..h {
        for x in 0..w {
            if panel(x, y) {
                *first.depth.get_mut(x, y) *= 0.6;
                *first.rgb.get_mut(x, y) = [0.8, 0.2, 0.2];
            }
        }
    }
    p.process(first).unwrap();
    let seen = p.process(demo.frame(1).unwrap()).unwrap();
    assert!(seen.tracked);
    // The panel covers a quarter of the view.
    assert!(
        seen.behind_fraction > 0.15,
        "behind the map {:.3}",
        seen.behind_fraction
    );
    assert!(
        seen.dynamic_fraction < 0.01,
        "dynamic {:.3}",
        seen.dynamic_fraction
    );
    let mut last = seen;
    for i in 2..demo.len() {
        last = p.process(demo.frame(i).unwrap()).unwrap();
        assert!(last.tracked, "frame {i} lost");
    }
    assert!(
        last.behind_fraction < 0.01,
        "the map is corrected: {:.3} still behind",
        last.behind_fraction
    );
    let a = ate(&demo.groundtruth, p.trajectory(), &evo_ate()).unwrap();
    assert!(a.stats.rmse < 0.03, "ATE {} m", a.stats.rmse);
}

#[test]
fn frames_without_depth_do_not_break_the_pipeline() {
    let demo = DemoRoom::new(20);
    let mut p = Pipeline::new(no_network()).unwrap();
    for i in 0..demo.len() {
        let mut f = demo.frame(i).unwrap();
        if i < 3 {
            // An empty depth image (sensor warming up, or a broken frame).
            f.depth.as_mut_slice().fill(0.0);
        }
        let r = p.process(f).unwrap();
        assert_eq!(r.pose.is_none(), i < 3, "frame {i}");
    }
    assert_eq!(p.trajectory().len(), 17, "no pose without depth");
    assert!(p.trajectory().poses.iter().all(|q| q.is_finite()));
    assert!(
        !p.background().is_empty(),
        "the map starts once depth arrives"
    );
}

#[test]
fn garbage_frames_fail_tracking_and_the_pipeline_recovers() {
    let demo = DemoRoom::new(45);
    let mut p = Pipeline::new(no_network()).unwrap();
    let mut rng = fastrand::Rng::with_seed(1);
    let mut failed = 0;
    let mut lost = Vec::new();
    for i in 0..demo.len() {
        let mut f = demo.frame(i).unwrap();
        if (15..22).contains(&i) {
            // A frame that matches nothing: noise colour, random depth.
            for c in f.rgb.as_mut_slice() {
                *c = [rng.f32(), rng.f32(), rng.f32()];
            }
            for d in f.depth.as_mut_slice() {
                *d = 0.5 + 4.0 * rng.f32();
            }
        }
        let r = p.process(f).unwrap();
        if !r.tracked {
            failed += 1;
            lost.push(i);
        }
    }
    // Measured: frames 15–19 are lost (the fifth failure begins the next local map); from
    // frame 20 tracking passes its check again (frames 21–30 were lost too before failed
    // frames were relocalised against the latest keyframes).
    assert!(
        lost.iter().all(|&i| i >= 15),
        "lost before the garbage: {lost:?}"
    );
    assert!(
        lost.iter().all(|&i| i < demo.len() - 10),
        "not recovered by the end: {lost:?}"
    );
    assert!(
        failed >= 5,
        "{failed} failures detected on 7 garbage frames"
    );
    assert!(
        p.local_maps().count() >= 2,
        "recovery starts a new local map"
    );
    assert!(p.trajectory().poses.iter().all(|q| q.is_finite()));
}

#[test]
fn tracks_a_synthetic_room_rendered_by_the_independent_rasteriser() {
    // Data not made by the splat renderer: the triangle rasteriser of the synthetic crate with its
    // Kinect-like sensor model, read back through the dataset reader like a recording.
    let dir = std::env::temp_dir().join(format!("pgslam-synth-room-{}", std::process::id()));
    let cfg = synthetic::SynthConfig {
        frames: 45,
        width: 320,
        height: 240,
        ..synthetic::SynthConfig::default()
    };
    synthetic::write_sequence(&cfg, &dir, &mut |_| {}).unwrap();
    let seq = Sequence::open(&dir, &OpenOptions::default()).unwrap();
    let mut p = Pipeline::new(PipelineConfig {
        resolution: pgslam::Resolution::Full,
        ..no_network()
    })
    .unwrap();
    for f in seq.frames() {
        p.process(f.unwrap()).unwrap();
    }
    let gt = seq.groundtruth.as_ref().unwrap();
    let a = ate(gt, p.trajectory(), &evo_ate()).unwrap();
    // A camera that stands still scores the path's own spread; tracking must do far better.
    let mut still = datasets::Trajectory::default();
    for t in &gt.timestamps {
        still.push(*t, gt.poses[0]);
    }
    let s = ate(gt, &still, &evo_ate()).unwrap();
    eprintln!(
        "synthetic room: ATE {:.2} cm, standing still {:.2} cm",
        100.0 * a.stats.rmse,
        100.0 * s.stats.rmse
    );
    assert_eq!(a.stats.pairs, 45);
    assert!(
        a.stats.rmse < 0.2 * s.stats.rmse,
        "ATE {} m vs {} m standing still",
        a.stats.rmse,
        s.stats.rmse
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs the pipeline over `seq` and returns its ATE (m).
fn ate_of(seq: &Sequence, cfg: PipelineConfig, frames: usize) -> f64 {
    let mut p = Pipeline::new(cfg).unwrap();
    for f in seq.frames().take(frames) {
        p.process(f.unwrap()).unwrap();
    }
    ate(
        seq.groundtruth.as_ref().unwrap(),
        p.trajectory(),
        &AteOptions::TUM,
    )
    .unwrap()
    .stats
    .rmse
}

#[test]
fn masked_tracking_beats_unmasked_tracking_with_a_person_walking_by() {
    let (dir, seq) = walking_human(90, "walking");
    let full = PipelineConfig {
        resolution: pgslam::Resolution::Full,
        ..no_network()
    };
    let mut unmasked = full;
    unmasked.perception.geometric = false;
    let (with, without) = (ate_of(&seq, full, 90), ate_of(&seq, unmasked, 90));
    eprintln!(
        "walking_human: ATE {:.2} cm with masks, {:.2} cm without",
        100.0 * with,
        100.0 * without
    );
    // Measured: 1.31 cm with the geometric masks, 36.9 cm without (the person is tracked).
    assert!(with < 0.02, "masked ATE {with} m");
    assert!(
        without > 5.0 * with,
        "unmasked {without} m vs masked {with} m"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The synthetic `crowd` (two people and a box, seed 7, 640×480 at half resolution, 150
/// frames), defaults without the detector: the box moves about 1.6 px a frame, so for tens of
/// frames most of it still overlaps its own Gaussians, mapped at the first frame. Only with
/// the movers extended over their own surface is enough of it kept out of tracking.
/// Measured (2026-12-21): 1.95 cm; 3.98 cm with `surface_px = 0` (seeds 3 and 11: 1.59 and
/// 1.57 cm, `pgslam run`).
#[test]
fn the_synthetic_crowd_is_tracked_to_2_cm_with_its_slow_box_masked_whole() {
    let (dir, seq) = synthetic_sequence(synthetic::ScenePreset::Crowd, 150, (640, 480), "crowd");
    let a = ate_of(&seq, no_network(), 150);
    eprintln!("synthetic crowd, 150 frames: ATE {:.2} cm", 100.0 * a);
    assert!(a < 0.02, "crowd ATE {a} m");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// fr1_rpy head240 with the defaults: the static sequence must not get worse than 3.1 cm, and
/// on its frames without people (a man sits behind the monitor in frames 145–178 and 226–239,
/// checked by eye; the detectors find him) the dynamic masks must cover under 1 % of the
/// pixels. Measured (2026-12-21): 2.86 cm (2.89 with CenterNet's input at 512 × 512); 0.84 %
/// dynamic (1.30 % before the thin bands along the map's edges were told from movers), 0.5 %
/// of all pixels left out as such bands.
#[test]
#[ignore = "needs PGSLAM_DATA"]
fn fr1_rpy_keeps_its_accuracy_and_its_person_free_frames_are_not_called_dynamic() {
    let seq = real("tum/rgbd_dataset_freiburg1_rpy_head240");
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let person = |i: usize| (145..=178).contains(&i) || (226..=239).contains(&i);
    let (mut dynamic, mut n) = (0.0, 0);
    for (i, f) in seq.frames().enumerate() {
        let report = p.process(f.unwrap()).unwrap();
        if !person(i) {
            dynamic += report.dynamic_fraction;
            n += 1;
        }
    }
    let a = ate(
        seq.groundtruth.as_ref().unwrap(),
        p.trajectory(),
        &AteOptions::TUM,
    )
    .unwrap();
    let dynamic = dynamic / n as f64;
    eprintln!(
        "fr1_rpy head240: ATE {:.2} cm, {:.2} % dynamic on the {n} frames without people",
        100.0 * a.stats.rmse,
        100.0 * dynamic
    );
    assert_eq!(a.stats.pairs, 240);
    assert!(a.stats.rmse <= 0.031, "ATE {} m", a.stats.rmse);
    assert!(
        dynamic < 0.01,
        "{dynamic} of the person-free pixels dynamic"
    );
}

/// The first 120 frames of the real Bonn `crowd` slice: ATE (m) and the person ids seen.
fn bonn_first_120(cfg: PipelineConfig) -> (f64, std::collections::BTreeSet<u32>) {
    let seq = real("bonn/rgbd_bonn_crowd_200-449");
    let mut p = Pipeline::new(cfg).unwrap();
    let mut ids = std::collections::BTreeSet::new();
    for f in seq.frames().take(120) {
        p.process(f.unwrap()).unwrap();
        ids.extend(p.latest_instances().map(|t| t.id));
    }
    let a = ate(
        seq.groundtruth.as_ref().unwrap(),
        p.trajectory(),
        &AteOptions::TUM,
    )
    .unwrap()
    .stats
    .rmse;
    (a, ids)
}

/// The first 120 frames of the real Bonn `crowd` slice with the default masks (person
/// detectors MoveNet and CenterNet, geometric check, ghost removal). Measured (2026-12-21, with
/// CenterNet's input at a long side of 320): ATE 4.53 cm (4.63 at 512 × 512), 4.63 cm with
/// MoveNet alone; earlier builds measured 11.6 cm with the geometric
/// masks alone and 197.7 cm without masks (33 tracking failures).
#[test]
#[ignore = "needs PGSLAM_DATA"]
fn tracks_the_first_120_real_bonn_crowd_frames_with_people_masked() {
    let (a, ids) = bonn_first_120(PipelineConfig::default());
    eprintln!(
        "Bonn crowd, first 120 frames, default masks: ATE {:.2} cm, person ids {ids:?}",
        100.0 * a
    );
    assert!(a < 0.06, "Bonn crowd ATE {a} m");
}

/// The detector's people keep their ids: three people are detected in these frames by
/// MoveNet, and the man on the right, hidden by the one in front in frames 104–108, keeps his
/// id (measured: 3 ids, 4 without re-identification by position, `[perception.instances]
/// reid_frames = 0`). With CenterNet's people too the tracker gives 5: the man in the red
/// sweater, out of view over frames 70–103, comes back with a new id, and a one-frame 341 px
/// mask on a chair (frame 41) gets one.
#[test]
#[ignore = "needs PGSLAM_DATA"]
fn the_bonn_crowd_people_keep_their_ids() {
    let mut cfg = PipelineConfig::default();
    cfg.perception.persons.centernet = false;
    let (a, ids) = bonn_first_120(cfg);
    eprintln!(
        "Bonn crowd, first 120 frames, MoveNet alone: ATE {:.2} cm, person ids {ids:?}",
        100.0 * a
    );
    assert!(ids.len() <= 3, "three people got ids {ids:?}");
}

#[test]
fn a_detector_that_cannot_load_stops_the_run_naming_the_setting_that_runs_without_it() {
    let dir = std::env::temp_dir().join("pgslam-no-models-here");
    let source = perception::PersonDetector::load(
        &dir,
        &dir.join("libonnxruntime.so"),
        perception::PersonConfig::default(),
    )
    .err()
    .unwrap();
    let e = pgslam::Error::Detector { source }.to_string();
    assert!(
        e.contains("movenet_multipose.onnx")
            && e.contains("network = false")
            && e.contains("cargo xtask setup"),
        "{e}"
    );
}

#[test]
fn precomputed_masks_keep_the_person_out_and_a_missing_mask_is_an_error() {
    let (dir, seq) = walking_human(60, "premasks");
    let mut cfg = PipelineConfig {
        resolution: pgslam::Resolution::Full,
        ..no_network()
    };
    cfg.perception.geometric = false;
    let masks = || perception::PrecomputedMasks::open(&dir.join("masks")).unwrap();
    let mut p = Pipeline::new(cfg).unwrap().with_precomputed_masks(masks());
    for f in seq.frames() {
        p.process(f.unwrap()).unwrap();
    }
    let gt = seq.groundtruth.as_ref().unwrap();
    let masked = ate(gt, p.trajectory(), &AteOptions::TUM)
        .unwrap()
        .stats
        .rmse;
    let unmasked = ate_of(&seq, cfg, 60);
    eprintln!(
        "walking_human, ground-truth masks: ATE {:.2} cm, without {:.2} cm",
        100.0 * masked,
        100.0 * unmasked
    );
    // Measured: 0.47 cm with the ground-truth masks, 15.8 cm without any mask.
    assert!(masked < 0.02, "ATE with precomputed masks {masked} m");
    assert!(unmasked > 5.0 * masked, "{unmasked} m vs {masked} m");
    // A frame whose mask file is gone stops the run, naming the folder.
    let first = seq.entries[0].timestamp_s;
    std::fs::remove_file(dir.join("masks").join(format!("{first:.6}.png"))).unwrap();
    let mut p = Pipeline::new(cfg).unwrap().with_precomputed_masks(masks());
    let e = p
        .process(seq.frame(0).unwrap())
        .and_then(|_| p.process(seq.frame(0).unwrap()));
    let e = e.unwrap_err().to_string();
    assert!(e.contains("masks") && e.contains("no mask"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A fast handheld pan (up to about 50 °/s) and tilt through the demo room, 30 Hz.
fn fast_pan(frames: usize) -> Vec<Pose> {
    (0..frames)
        .map(|i| {
            let t = i as f64 / 30.0;
            Pose {
                rotation: DQuat::from_rotation_y(0.3 * (t * 3.0).sin())
                    * DQuat::from_rotation_x(0.1 * (t * 2.3).sin()),
                translation: DVec3::new(
                    0.1 * t.sin(),
                    -0.1 + 0.05 * (t * 2.0).sin(),
                    0.3 + 0.1 * (t * 1.7).sin(),
                ),
            }
        })
        .collect()
}

/// The ATE of the pipeline under `cfg` on the demo room's frames, each changed by `prepare`
/// (what a sensor makes of it) before the pipeline sees it.
fn demo_ate(demo: &DemoRoom, cfg: PipelineConfig, prepare: &dyn Fn(&mut splat_core::Frame)) -> f64 {
    let mut p = Pipeline::new(cfg).unwrap();
    for i in 0..demo.len() {
        let mut f = demo.frame(i).unwrap();
        prepare(&mut f);
        p.process(f).unwrap();
    }
    ate(&demo.groundtruth, p.trajectory(), &evo_ate())
        .unwrap()
        .stats
        .rmse
}

/// The check the sensor-model tests share: the fault costs the clean ATE at least 3 mm, and
/// its correction gives back at least three quarters of that.
fn assert_corrected(fault: &str, clean: f64, as_is: f64, corrected: f64) {
    assert!(
        as_is > clean + 0.003,
        "the {fault} costs: {as_is} m against {clean} m"
    );
    assert!(
        corrected - clean < 0.25 * (as_is - clean),
        "{fault}: corrected {corrected} m; as is {as_is} m; without it {clean} m"
    );
}

/// The demo room read by a rolling shutter of known readout: rectifying with that readout
/// (`rolling_shutter_readout_s`) brings the ATE back to nearly what a global shutter gives.
#[test]
fn rectifying_a_known_rolling_shutter_recovers_the_global_shutters_ate() {
    let readout = 0.03;
    let run = |demo: &DemoRoom, readout_s: f64| {
        let mut cfg = no_network();
        cfg.rolling_shutter_readout_s = readout_s;
        demo_ate(demo, cfg, &|_| {})
    };
    let global = run(&DemoRoom::along(fast_pan(45)), 0.0);
    let sheared = DemoRoom::along(fast_pan(45)).with_rolling_shutter(readout);
    let (as_is, rectified) = (run(&sheared, 0.0), run(&sheared, readout));
    // Measured: 1.45 cm with a global shutter, 2.07 cm with the shutter taken as global,
    // 1.52 cm rectified.
    assert_corrected("shear", global, as_is, rectified);
}

/// The demo room seen by a depth sensor that reads flat surfaces as a shallow bowl (each depth
/// shortened by 1 + d1·r², as `datasets::DepthCorrection` models it): the panning camera's
/// geometry bends with it and tracking drifts; corrected with the same coefficient, it tracks
/// as the true depth does.
#[test]
fn correcting_a_known_depth_distortion_recovers_the_true_depths_ate() {
    let d1 = 0.1;
    let demo = DemoRoom::along(fast_pan(45));
    let bowl =
        datasets::DepthCorrection::try_new(demo.frame(0).unwrap().intrinsics, [d1, 0.0]).unwrap();
    let run = |depth: &dyn Fn(&mut splat_core::DepthImage)| {
        demo_ate(&demo, no_network(), &|f| depth(&mut f.depth))
    };
    // What the sensor stores: the true depth divided by the factor the correction multiplies by.
    let distort = |d: &mut splat_core::DepthImage| {
        let mut ones = splat_core::DepthImage::new(d.width(), d.height(), 1.0);
        bowl.apply(&mut ones);
        for (v, f) in d.as_mut_slice().iter_mut().zip(ones.as_slice()) {
            *v /= f;
        }
    };
    let truth = run(&|_| {});
    let as_is = run(&distort);
    let corrected = run(&|d| {
        distort(d);
        bowl.apply(d);
    });
    // Measured: 1.45 cm with the true depth, 6.69 cm distorted, 1.52 cm corrected.
    assert_corrected("bowl", truth, as_is, corrected);
}

/// The demo room seen through a lens that darkens the image towards its edges by up to 30 %
/// (V = 1 − 0.6·r², as `datasets::Vignetting` models it): the darkening turns with the
/// panning camera and pulls the photometric alignment; removed with the same coefficient, the
/// frames track as the unvignetted ones do (colour alone).
#[test]
fn removing_a_known_vignetting_recovers_the_unvignetted_ate() {
    let demo = DemoRoom::along(fast_pan(45));
    let k = demo.frame(0).unwrap().intrinsics;
    let lens = datasets::Vignetting::try_new(k, [-0.6, 0.0]).unwrap();
    // What the lens does: each colour times V. V is read off `apply` on a dim grey image,
    // which it divides by V without reaching the clip at 1.
    let mut grey = splat_core::RgbImage::new(k.width, k.height, [0.1; 3]);
    lens.apply(&mut grey);
    let darken = |f: &mut splat_core::Frame| {
        for (c, g) in f.rgb.as_mut_slice().iter_mut().zip(grey.as_slice()) {
            *c = std::array::from_fn(|ch| c[ch] * 0.1 / g[ch]);
        }
    };
    // Tracked on colour alone: the demo room's depth, exact and everywhere, would hold the
    // pose by itself, where Bonn's white wall at 3 m holds it little.
    let colour_alone = || {
        let mut cfg = no_network();
        cfg.tracking.weights.lambda_d = 0.0;
        cfg
    };
    let truth = demo_ate(&demo, colour_alone(), &|_| {});
    let as_is = demo_ate(&demo, colour_alone(), &darken);
    let corrected = demo_ate(&demo, colour_alone(), &|f| {
        darken(f);
        lens.apply(&mut f.rgb);
    });
    // Measured: 1.61 cm unvignetted, 7.68 cm vignetted, 1.65 cm corrected (with the depth
    // term as well, 1.45 / 1.54 / 1.49 cm: the demo room's depth holds the pose by itself).
    assert_corrected("vignetting", truth, as_is, corrected);
}
