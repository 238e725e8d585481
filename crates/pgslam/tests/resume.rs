//! Checkpoint and resume: an interrupted or failed run, resumed, ends with the trajectory of
//! an uninterrupted run (CPU backend, to 1e-6 m), and a checkpoint of another run is refused.

#![allow(clippy::unwrap_used)]

use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use datasets::{FrameSource, Trajectory};
use pgslam::{BadFramePolicy, Error, Pipeline, PipelineConfig, RunOptions, RunStatus};
use splat_core::Frame;
use synthetic::DemoRoom;

const FRAMES: usize = 60;

fn config() -> PipelineConfig {
    let mut c = PipelineConfig::default();
    c.perception.network = false;
    c
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pgslam-resume-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn options(dir: &Path, resume: bool) -> RunOptions {
    RunOptions {
        results: Some(dir.to_path_buf()),
        checkpoint_every: 2,
        resume,
        ..RunOptions::default()
    }
}

/// The demo, failing to load frames from `fail_from` on while `failing` is set.
struct Flaky {
    demo: DemoRoom,
    fail_from: usize,
    failing: Cell<bool>,
}

impl FrameSource for Flaky {
    type Error = std::io::Error;

    fn name(&self) -> String {
        self.demo.name()
    }

    fn len(&self) -> usize {
        self.demo.len()
    }

    fn frame(&self, i: usize) -> Result<Frame, std::io::Error> {
        if self.failing.get() && i >= self.fail_from {
            return Err(std::io::Error::other("the disk went away"));
        }
        Ok(self.demo.frame(i).unwrap())
    }

    fn groundtruth(&self) -> Option<&Trajectory> {
        self.demo.groundtruth()
    }
}

fn uninterrupted() -> Trajectory {
    let run = pgslam::run(
        Pipeline::new(config()).unwrap(),
        &DemoRoom::new(FRAMES),
        &RunOptions::default(),
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap();
    run.pipeline.trajectory().clone()
}

fn assert_same(a: &Trajectory, b: &Trajectory) {
    assert_eq!(a.timestamps, b.timestamps);
    let worst = a
        .poses
        .iter()
        .zip(&b.poses)
        .map(|(p, q)| (p.translation - q.translation).length())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-6, "resumed trajectory differs by {worst} m");
}

#[test]
fn an_interrupted_run_resumes_to_the_uninterrupted_trajectory() {
    let dir = scratch("interrupt");
    let stopped = pgslam::run(
        Pipeline::new(config()).unwrap(),
        &DemoRoom::new(FRAMES),
        &options(&dir, false),
        &mut |p| {
            if p.processed == 27 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )
    .unwrap();
    assert_eq!(stopped.summary.status, RunStatus::Interrupted);
    assert_eq!(stopped.summary.frames_done, 27);
    let resumed = pgslam::run(
        Pipeline::new(config()).unwrap(),
        &DemoRoom::new(FRAMES),
        &options(&dir, true),
        &mut |p| {
            assert!(p.processed > 27, "frame {} handled again", p.processed);
            ControlFlow::Continue(())
        },
    )
    .unwrap();
    assert_eq!(resumed.summary.status, RunStatus::Complete);
    assert_eq!(resumed.summary.frames_done, FRAMES);
    let expected = uninterrupted();
    assert_same(resumed.pipeline.trajectory(), &expected);
    let written = Trajectory::read_tum(&dir.join("trajectory.txt")).unwrap();
    assert_eq!(written.len(), FRAMES);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failed_run_resumes_from_its_last_checkpoint() {
    let dir = scratch("failed");
    let source = Flaky {
        demo: DemoRoom::new(FRAMES),
        fail_from: 41,
        failing: Cell::new(true),
    };
    let opts = RunOptions {
        on_bad_frame: BadFramePolicy::Stop,
        ..options(&dir, false)
    };
    let e = pgslam::run(
        Pipeline::new(config()).unwrap(),
        &source,
        &opts,
        &mut |_| ControlFlow::Continue(()),
    )
    .err()
    .unwrap();
    assert!(matches!(e, Error::Frame { index: 41, .. }), "{e}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(summary.contains("\"failed\""), "{summary}");
    source.failing.set(false);
    let resumed = pgslam::run(
        Pipeline::new(config()).unwrap(),
        &source,
        &RunOptions {
            on_bad_frame: BadFramePolicy::Stop,
            ..options(&dir, true)
        },
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap();
    assert_eq!(resumed.summary.status, RunStatus::Complete);
    assert_same(resumed.pipeline.trajectory(), &uninterrupted());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_checkpoint_of_another_run_or_a_corrupt_one_is_refused() {
    let dir = scratch("refused");
    pgslam::run(
        Pipeline::new(config()).unwrap(),
        &DemoRoom::new(12),
        &options(&dir, false),
        &mut |p| {
            if p.processed == 8 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )
    .unwrap();
    let resume = |cfg: PipelineConfig, opts: RunOptions| {
        pgslam::run(
            Pipeline::new(cfg).unwrap(),
            &DemoRoom::new(12),
            &opts,
            &mut |_| ControlFlow::Continue(()),
        )
        .err()
        .unwrap()
        .to_string()
    };
    let mut other = config();
    other.keyframe_every = 3;
    let e = resume(other, options(&dir, true));
    assert!(
        e.contains("checkpoint.bin") && e.contains("configuration differs"),
        "{e}"
    );
    let e = resume(
        config(),
        RunOptions {
            stride: 2,
            ..options(&dir, true)
        },
    );
    assert!(e.contains("stride 1"), "{e}");
    let path = dir.join("checkpoint.bin");
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let e = resume(config(), options(&dir, true));
    assert!(e.contains("checksum"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
