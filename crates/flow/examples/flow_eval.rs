//! Scores DIS presets on image pairs with exact ground truth (the Rust half of
//! `bench/flow_vs_opencv.py`): `cargo run --release -p flow --example flow_eval -- DIR`, where
//! `DIR/pairs.txt` lists `A.png B.png GT.flo VALID.png` per line (paths relative to DIR);
//! further arguments restrict the presets (`-- DIR medium fast`).
//! Prints JSON: per preset the mean endpoint error over valid pixels and the median time per
//! pair.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use datasets::read_rgb;
use flow::{Dis, OpticalFlow, Preset, flo};

/// Timed runs per pair; the median is reported.
const RUNS: usize = 5;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(
        args.next()
            .context("usage: flow_eval DIR [PRESET...] (with DIR/pairs.txt)")?,
    );
    let only: Vec<Preset> = args.map(|a| a.parse()).collect::<Result<_, _>>()?;
    let list = dir.join("pairs.txt");
    let text = std::fs::read_to_string(&list).with_context(|| list.display().to_string())?;
    let mut pairs = Vec::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let f: Vec<&str> = line.split_whitespace().collect();
        let [a, b, gt, valid] = f[..] else {
            anyhow::bail!("{}:{}: expected 4 paths", list.display(), n + 1);
        };
        let valid_img = read_rgb(&dir.join(valid))?;
        let mask: Vec<bool> = valid_img.as_slice().iter().map(|p| p[0] > 0.5).collect();
        pairs.push((
            read_rgb(&dir.join(a))?,
            read_rgb(&dir.join(b))?,
            flo::read_flo(&dir.join(gt))?,
            mask,
        ));
    }
    // An empty list would print a table of NaNs that looks like a result.
    anyhow::ensure!(!pairs.is_empty(), "{}: lists no pair", list.display());
    let mut out = serde_json::Map::new();
    for (name, preset) in [
        ("ultrafast", Preset::UltraFast),
        ("fast", Preset::Fast),
        ("medium", Preset::Medium),
        ("accurate", Preset::Accurate),
    ] {
        if !only.is_empty() && !only.contains(&preset) {
            continue;
        }
        let dis = Dis::new(preset);
        let (mut epe, mut times) = (0.0, Vec::new());
        for (a, b, gt, mask) in &pairs {
            let mut result = None;
            for _ in 0..RUNS {
                let t = Instant::now();
                result = Some(dis.flow(a, b)?);
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let f = result.context("RUNS > 0")?;
            epe += f.endpoint_error(gt, Some(mask))?;
        }
        times.sort_by(f64::total_cmp);
        out.insert(
            name.into(),
            serde_json::json!({
                "epe": epe / pairs.len() as f64,
                "ms_median": times[times.len() / 2],
                "pairs": pairs.len(),
            }),
        );
    }
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}
