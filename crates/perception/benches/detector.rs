//! Criterion bench of the person detector on real frames at the pipeline's processing
//! resolution (320×240): MoveNet, CenterNet and selfie segmentation each, and the whole
//! `PersonDetector::detect` with depth, on every 25th frame of the Bonn `crowd` slice:
//! `cargo bench -p perception --bench detector`. Needs `PGSLAM_DATA` and ONNX Runtime
//! (`cargo xtask setup` or `ORT_DYLIB_PATH`); without either it says so and measures nothing.
//! Inside `pgslam run` the networks share the cores with the other stages, so the pipeline's
//! `stage_ms.detection` is the figure that counts there (`docs/tuning.md`).

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use datasets::{OpenOptions, Sequence};
use perception::centernet::CenterNet;
use perception::{MultiPose, PersonConfig, PersonDetector, PersonSegmenter};
use splat_core::Frame;

const SLICE: &str = "bonn/rgbd_bonn_crowd_200-449";

/// Every 25th frame of the slice at half resolution, or why there are none.
fn frames() -> Result<Vec<Frame>, String> {
    let data = std::env::var_os("PGSLAM_DATA").ok_or("PGSLAM_DATA is not set")?;
    let seq = Sequence::open(&PathBuf::from(data).join(SLICE), &OpenOptions::default())
        .map_err(|e| e.to_string())?;
    (0..seq.len())
        .step_by(25)
        .map(|i| {
            seq.frame(i)
                .map(|f| f.downscaled(2))
                .map_err(|e| e.to_string())
        })
        .collect()
}

fn detector(c: &mut Criterion) {
    let runtime = ort_env::runtime_from_env().map_err(|e| e.to_string());
    let (frames, runtime) = match (frames(), runtime) {
        (Ok(f), Ok(r)) => (f, r),
        (Err(why), _) | (_, Err(why)) => {
            eprintln!("detector bench skipped: {why}");
            return;
        }
    };
    let models = perception::models_dir();
    let movenet = MultiPose::load(
        &models.join("human-models/movenet_multipose.onnx"),
        &runtime,
    )
    .expect("MoveNet");
    let centernet = CenterNet::load(
        &models.join("human-models/centernet.onnx"),
        &runtime,
        PersonConfig::default().centernet_long_side,
    )
    .expect("CenterNet");
    let selfie =
        PersonSegmenter::load(&models.join("mediapipe/selfie_segmentation.onnx"), &runtime)
            .expect("selfie segmentation");
    // As `pgslam` runs it: without BlazePose's landmarks, which only the body model would use.
    let as_pgslam = PersonConfig {
        landmarks: false,
        ..PersonConfig::default()
    };
    let persons = PersonDetector::load(&models, &runtime, as_pgslam).expect("detector");
    let mut group = c.benchmark_group("person_detector_bonn_320x240");
    group.sample_size(10);
    let mut per_frame = |name: &str, run: &dyn Fn(&Frame)| {
        group.bench_function(name, |b| b.iter(|| frames.iter().for_each(run)));
    };
    per_frame("movenet", &|f| drop(movenet.detect(&f.rgb).expect("run")));
    per_frame("centernet", &|f| {
        drop(centernet.detect(&f.rgb).expect("run"))
    });
    per_frame("selfie_segmentation", &|f| {
        drop(selfie.probability(&f.rgb).expect("run"))
    });
    per_frame("detect_with_depth", &|f| {
        let depth = Some((&f.depth, &f.intrinsics));
        drop(persons.detect(&f.rgb, depth).expect("detect"))
    });
    group.finish();
}

criterion_group!(benches, detector);
criterion_main!(benches);
