//! Gauss–Newton alignment vs the paper's Adam pose optimisation, frame to model, on real data.
//!
//! ```text
//! cargo run --release -p tracking --example tracking_compare -- SEQ_DIR [--pairs N] [--adam-iters K]
//! ```
//! For N frame pairs spread over the sequence: a local map is built from frame i−1 at its
//! ground-truth pose, frame i is localised from the zero-motion prior by each optimiser, and
//! the error against ground truth and the time are reported (half resolution, 2 threads here).

use std::time::Instant;

use datasets::{Association, OpenOptions, Sequence, associate};
use mapping_bg::{LocalMap, MappingConfig};
use splat_core::CpuRasterizer;
use tracking::{AdamPoseConfig, CameraTracker, TrackingConfig, adam_localize};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().ok_or_else(|| {
        anyhow::anyhow!("usage: tracking_compare SEQ_DIR [--pairs N] [--adam-iters K]")
    })?;
    let (mut pairs, mut adam_iters) = (12usize, 100usize);
    while let Some(a) = args.next() {
        let v: usize = args
            .next()
            .ok_or_else(|| anyhow::anyhow!("{a} needs a value"))?
            .parse()?;
        match a.as_str() {
            "--pairs" => pairs = v,
            "--adam-iters" => adam_iters = v,
            _ => anyhow::bail!("unknown argument {a}"),
        }
    }
    let seq = Sequence::open(std::path::Path::new(&dir), &OpenOptions::default())?;
    let gt = seq
        .groundtruth
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("needs ground truth"))?;
    let stamps: Vec<f64> = seq.entries.iter().map(|e| e.timestamp_s).collect();
    let matched = associate(&stamps, &gt.timestamps, 0.02, 0.0, Association::Nearest);
    let pose_of = |i: usize| matched.iter().find(|m| m.0 == i).map(|m| gt.poses[m.1]);
    let mapping = MappingConfig::default();
    let adam_cfg = AdamPoseConfig {
        iterations: adam_iters,
        ..AdamPoseConfig::default()
    };
    let (mut gn_err, mut ad_err, mut gn_ms, mut ad_ms, mut prior_err) =
        (vec![], vec![], 0.0, 0.0, vec![]);
    let step = (seq.len() - 1) / pairs.max(1);
    for k in 0..pairs {
        let i = 1 + k * step;
        let (Some(p0), Some(p1)) = (pose_of(i - 1), pose_of(i)) else {
            continue;
        };
        let f0 = seq.frame(i - 1)?.downscaled(2);
        let f1 = seq.frame(i)?.downscaled(2);
        let mut map = LocalMap::new(0, f0, p0, &mapping);
        map.optimize(&mut CpuRasterizer, &mapping)?;
        let err = |p: splat_core::Pose| {
            let e = p.inverse() * p1;
            (e.translation.length(), e.angle_rad().to_degrees())
        };
        prior_err.push(err(p0));
        let t = Instant::now();
        let mut tracker = CameraTracker::new(TrackingConfig::default());
        let gn = tracker.track(&mut CpuRasterizer, &map.cloud, &f1, p0)?;
        gn_ms += t.elapsed().as_secs_f64() * 1e3;
        gn_err.push(err(gn.pose));
        let t = Instant::now();
        let (ad, _) = adam_localize(&mut CpuRasterizer, &map.cloud, &f1, p0, &adam_cfg)?;
        ad_ms += t.elapsed().as_secs_f64() * 1e3;
        ad_err.push(err(ad));
    }
    let n = gn_err.len() as f64;
    let mean = |v: &[(f64, f64)]| {
        let (a, b) = v.iter().fold((0.0, 0.0), |s, e| (s.0 + e.0, s.1 + e.1));
        (100.0 * a / n, b / n)
    };
    let (pt, pr) = mean(&prior_err);
    let (gt_, gr) = mean(&gn_err);
    let (at, ar) = mean(&ad_err);
    println!("{} pairs of {}", gn_err.len(), seq.name);
    println!("zero-motion prior : {pt:6.2} cm {pr:6.3}°");
    println!(
        "Gauss–Newton/LM   : {gt_:6.2} cm {gr:6.3}°  {:8.1} ms/frame",
        gn_ms / n
    );
    println!(
        "Adam ({adam_iters} iters)   : {at:6.2} cm {ar:6.3}°  {:8.1} ms/frame",
        ad_ms / n
    );
    Ok(())
}
