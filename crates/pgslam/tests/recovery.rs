//! Sensor blackouts: frames without depth get no pose, frames without image content are
//! tracked on depth alone and not mapped, and tracking resumes afterwards by relocalisation.

#![allow(clippy::unwrap_used)]

use std::ops::{ControlFlow, Range};
use std::path::PathBuf;

use datasets::{FrameSource, OpenOptions, Sequence, Trajectory};
use pgslam::{Blackout, Pipeline, PipelineConfig, RunOptions, RunSummary};
use splat_core::Frame;
use synthetic::DemoRoom;

/// `inner` with `frames` blacked out as `kind` says.
struct BlackedOut<S> {
    inner: S,
    frames: Range<usize>,
    kind: Blackout,
}

impl<S: FrameSource> FrameSource for BlackedOut<S> {
    type Error = S::Error;

    fn name(&self) -> String {
        self.inner.name()
    }

    fn len(&self) -> usize {
        self.inner.len()
    }

    fn frame(&self, i: usize) -> Result<Frame, S::Error> {
        let mut f = self.inner.frame(i)?;
        if self.frames.contains(&i) {
            match self.kind {
                Blackout::NoDepth => f.depth.as_mut_slice().fill(0.0),
                Blackout::NoImage => f.rgb.as_mut_slice().fill([0.0; 3]),
            }
        }
        Ok(f)
    }

    fn groundtruth(&self) -> Option<&Trajectory> {
        self.inner.groundtruth()
    }
}

fn run<S: FrameSource>(source: &S, config: PipelineConfig) -> (RunSummary, Trajectory) {
    let pipeline = Pipeline::new(config).unwrap();
    let run = pgslam::run(pipeline, source, &RunOptions::default(), &mut |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    let trajectory = run.pipeline.trajectory().clone();
    (run.summary, trajectory)
}

fn rmse(s: &RunSummary) -> f64 {
    s.ate.as_ref().unwrap().rmse_m
}

#[test]
fn a_depth_blackout_gets_no_poses_and_tracking_resumes_after_it() {
    let mut config = PipelineConfig::default();
    config.perception.network = false;
    let demo = BlackedOut {
        inner: DemoRoom::new(60),
        frames: 25..35,
        kind: Blackout::NoDepth,
    };
    let (s, trajectory) = run(&demo, config);
    assert_eq!(
        trajectory.len(),
        50,
        "no pose for the 10 blacked-out frames"
    );
    let stamps: Vec<f64> = (25..35)
        .map(|i| demo.inner.frame(i).unwrap().timestamp_s)
        .collect();
    assert!(trajectory.timestamps.iter().all(|t| !stamps.contains(t)));
    assert_eq!(s.blackout_frames.len(), 10);
    assert!(
        s.blackout_frames
            .iter()
            .all(|b| b.kind == Blackout::NoDepth && (25..35).contains(&b.index))
    );
    assert_eq!(s.tracking_failures, 0, "frame 35 is relocalised");
    assert!(rmse(&s) < 0.03, "ATE {} m", rmse(&s));
}

/// fr1_rpy head240 with 20 frames blacked out in the middle of its fast rotations: the ATE of
/// the frames with poses stays within 1.5× the clean run (issue 19).
#[test]
#[ignore = "needs PGSLAM_DATA"]
fn twenty_blackout_frames_in_fr1_rpy_cost_at_most_half_the_clean_ate_again() {
    let data = std::env::var("PGSLAM_DATA").expect("PGSLAM_DATA");
    let path = PathBuf::from(data).join("tum/rgbd_dataset_freiburg1_rpy_head240");
    let seq = || Sequence::open(&path, &OpenOptions::default()).unwrap();
    let (clean, _) = run(&seq(), PipelineConfig::default());
    for kind in [Blackout::NoDepth, Blackout::NoImage] {
        let source = BlackedOut {
            inner: seq(),
            frames: 100..120,
            kind,
        };
        let (s, trajectory) = run(&source, PipelineConfig::default());
        assert_eq!(s.blackout_frames.len(), 20, "{kind:?}");
        let poses = if kind == Blackout::NoDepth { 220 } else { 240 };
        assert_eq!(trajectory.len(), poses, "{kind:?}");
        assert!(
            rmse(&s) <= 1.5 * rmse(&clean),
            "{kind:?}: ATE {} m against {} m clean",
            rmse(&s),
            rmse(&clean)
        );
    }
}
