//! The run folder of `pgslam run` as a user meets it: streamed while the run goes, complete
//! after an interrupt, and bad frames skipped (or, on request, fatal) with their list lines
//! named.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const PGSLAM: &str = env!("CARGO_BIN_EXE_pgslam");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pgslam-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small synthetic TUM-layout sequence of a static room, and a config without the person
/// detector (no ONNX Runtime needed).
fn sequence(dir: &Path, frames: usize) -> (PathBuf, PathBuf) {
    let seq = dir.join("seq");
    let out = Command::new(PGSLAM)
        .args(["synth", "--preset", "static_room", "--width", "160"])
        .args(["--height", "120", "--frames", &frames.to_string(), "--out"])
        .arg(&seq)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let config = dir.join("config.toml");
    std::fs::write(&config, "[perception]\nnetwork = false\n").unwrap();
    (seq, config)
}

fn run(seq: &Path, config: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(PGSLAM)
        .arg("run")
        .arg(seq)
        .arg("--out")
        .arg(out)
        .arg("--config")
        .arg(config)
        .args(extra)
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap()
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn pose_lines(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join("trajectory.txt"))
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(str::to_owned)
        .collect()
}

/// The `n`-th entry (1-based data line) of a TUM list: its line number and file.
fn listed(seq: &Path, list: &str, n: usize) -> (usize, PathBuf) {
    let text = std::fs::read_to_string(seq.join(list)).unwrap();
    let (i, line) = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#'))
        .nth(n)
        .unwrap();
    (i + 1, seq.join(line.split_whitespace().nth(1).unwrap()))
}

#[test]
fn an_interrupted_run_finishes_its_frame_writes_everything_and_exits_130() {
    let dir = scratch("interrupt");
    let (seq, config) = sequence(&dir, 400);
    let out = dir.join("out");
    let mut child = Command::new(PGSLAM)
        .arg("run")
        .arg(&seq)
        .arg("--out")
        .arg(&out)
        .arg("--config")
        .arg(&config)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // While it runs: poses stream into trajectory.txt and the summary says so.
    let deadline = Instant::now() + Duration::from_secs(300);
    while pose_lines(&out).len() < 5 {
        assert!(Instant::now() < deadline, "no poses streamed");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(10));
    }
    let live = summary(&out);
    assert_eq!(live["status"], "running");
    assert!(live["frames_done"].as_u64().unwrap() >= 4, "{live}");
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted");
    let done = s["frames_done"].as_u64().unwrap() as usize;
    assert!((5..400).contains(&done), "{done} frames done");
    assert_eq!(pose_lines(&out).len(), done, "one pose per processed frame");
    assert!(s["keyframes"].as_u64().unwrap() > 0);
    assert!(std::fs::metadata(out.join("map.ply")).unwrap().len() > 0);
    let tmp: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(tmp.is_empty(), "temporary files left: {tmp:?}");
    // --resume takes the run up again from the checkpoint the interrupt wrote.
    let o = Command::new(PGSLAM)
        .arg("run")
        .arg(&seq)
        .arg("--out")
        .arg(&out)
        .arg("--resume")
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["status"], "complete");
    assert_eq!(s["frames_done"], 400);
    assert_eq!(pose_lines(&out).len(), 400);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_frames_are_skipped_and_listed_or_end_the_run_on_request() {
    let dir = scratch("bad");
    let (seq, config) = sequence(&dir, 12);
    let (rgb_line, rgb) = listed(&seq, "rgb.txt", 4);
    let png = std::fs::read(&rgb).unwrap();
    std::fs::write(&rgb, &png[..100]).unwrap(); // truncated
    let (depth_line, depth) = listed(&seq, "depth.txt", 7);
    std::fs::remove_file(&depth).unwrap();

    let out = dir.join("skip");
    let o = run(&seq, &config, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("skipped 2 unreadable frames"), "{stdout}");
    let s = summary(&out);
    assert_eq!(s["status"], "complete");
    assert_eq!(s["frames_done"], 10);
    let skipped = s["skipped_frames"].as_array().unwrap();
    assert_eq!(skipped.len(), 2);
    for (entry, (index, list, line, file)) in skipped.iter().zip([
        (4, "rgb.txt", rgb_line, &rgb),
        (7, "depth.txt", depth_line, &depth),
    ]) {
        assert_eq!(entry["index"], index);
        let reason = entry["reason"].as_str().unwrap();
        assert!(
            reason.contains(&format!("{list} line {line}"))
                && reason.contains(&file.display().to_string()),
            "{reason}"
        );
    }
    let stamps: Vec<String> = pose_lines(&out)
        .iter()
        .map(|l| l.split_whitespace().next().unwrap().to_owned())
        .collect();
    assert_eq!(stamps.len(), 10);
    let name = |p: &Path| p.file_stem().unwrap().to_string_lossy().into_owned();
    assert!(!stamps.contains(&name(&rgb)) && !stamps.contains(&name(&depth)));

    let out = dir.join("stop");
    let o = run(&seq, &config, &out, &["--on-bad-frame", "stop"]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains(&format!("rgb.txt line {rgb_line}"))
            && stderr.contains("summary.json status \"failed\""),
        "{stderr}"
    );
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert!(
        s["error"].as_str().unwrap().contains("cannot decode"),
        "{s}"
    );
    assert_eq!(pose_lines(&out).len(), 4, "the poses before the bad frame");
    assert_eq!(s["frames_done"], 4);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_depth_blackout_is_reported_as_it_starts_and_ends() {
    let dir = scratch("blackout");
    let (seq, config) = sequence(&dir, 16);
    for n in 6..9 {
        let (_, depth) = listed(&seq, "depth.txt", n);
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(160, 120)
            .save(&depth)
            .unwrap();
    }
    let out = dir.join("out");
    let o = run(&seq, &config, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: frame 6: no valid depth")
            && stderr.contains("frame 9: no valid depth over after 3 frames; tracking resumed"),
        "{stderr}"
    );
    let s = summary(&out);
    assert_eq!(s["blackout_frames"].as_array().unwrap().len(), 3);
    assert_eq!(pose_lines(&out).len(), 13);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_body_model_that_cannot_be_read_stops_the_run_naming_the_file() {
    let dir = scratch("body");
    let (seq, config) = sequence(&dir, 12);
    let missing = dir.join("missing.npz");
    let out = run(
        &seq,
        &config,
        &dir.join("run-missing"),
        &["--body", missing.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("missing.npz"),
        "{err}"
    );
    let corrupt = dir.join("corrupt.npz");
    std::fs::write(&corrupt, b"not a zip").unwrap();
    let out = run(
        &seq,
        &config,
        &dir.join("run-corrupt"),
        &["--body", corrupt.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("corrupt.npz"),
        "{err}"
    );
    // A model in the SMPL layout (OpenBody written as one) is taken.
    let good = dir.join("body.npz");
    smpl::open_body().save_npz(&good).unwrap();
    let out = run(
        &seq,
        &config,
        &dir.join("run-good"),
        &["--body", good.to_str().unwrap()],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
