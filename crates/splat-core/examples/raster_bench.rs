//! Machine-readable rasterizer benchmark: forward and backward time on a seeded scene.
//!
//! ```text
//! cargo run --release -p splat-core --example raster_bench -- \
//!     --width 640 --height 480 --gaussians 200000 --json
//! ```
//! Prints one JSON line `{"width","height","gaussians","fragments","fwd_ms","bwd_ms",
//! "fwd_mfrag_per_s","bwd_mfrag_per_s","threads"}`; times are medians over `--iters` runs
//! (default 7) after one warm-up. `fragments` counts the forward pass's (pixel, Gaussian) blend
//! evaluations; the backward rate divides the same count by the backward time.

#[path = "../benches/scene.rs"]
mod scene;

use std::time::Instant;

use splat_core::{Image, ImageGrads, RenderOptions, render};

struct Args {
    width: u32,
    height: u32,
    gaussians: usize,
    iters: usize,
    seed: u64,
    json: bool,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        width: 640,
        height: 480,
        gaussians: 200_000,
        iters: 7,
        seed: 1,
        json: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match flag.as_str() {
            "--width" => {
                a.width = value("--width")?
                    .parse()
                    .map_err(|e| format!("--width: {e}"))?
            }
            "--height" => {
                a.height = value("--height")?
                    .parse()
                    .map_err(|e| format!("--height: {e}"))?
            }
            "--gaussians" => {
                a.gaussians = value("--gaussians")?
                    .parse()
                    .map_err(|e| format!("--gaussians: {e}"))?
            }
            "--iters" => {
                a.iters = value("--iters")?
                    .parse()
                    .map_err(|e| format!("--iters: {e}"))?
            }
            "--seed" => {
                a.seed = value("--seed")?
                    .parse()
                    .map_err(|e| format!("--seed: {e}"))?
            }
            "--json" => a.json = true,
            "--help" | "-h" => {
                return Err(
                    "usage: raster_bench [--width W] [--height H] [--gaussians N] \
                            [--iters K] [--seed S] [--json]"
                        .into(),
                );
            }
            other => return Err(format!("unknown argument '{other}' (try --help)")),
        }
    }
    if a.width == 0 || a.height == 0 || a.gaussians == 0 || a.iters == 0 {
        return Err("width, height, gaussians and iters must be positive".into());
    }
    Ok(a)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let (cloud, camera) = scene::bench_scene(args.width, args.height, args.gaussians, args.seed);
    let opts = RenderOptions::default();
    let out = render(&cloud, &camera, &opts).expect("bench scene renders");
    let (w, h) = (args.width, args.height);
    let v_color = Image::new(w, h, [1e-3f32, -2e-3, 1.5e-3]);
    let v_depth = Image::new(w, h, 1e-3f32);
    let grads = ImageGrads {
        color: Some(&v_color),
        depth: Some(&v_depth),
        alpha: None,
    };
    out.backward(&cloud, &grads).expect("bench backward");

    let mut fwd = Vec::new();
    let mut bwd = Vec::new();
    for _ in 0..args.iters {
        let t = Instant::now();
        let out = render(&cloud, &camera, &opts).expect("bench scene renders");
        fwd.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        std::hint::black_box(out.backward(&cloud, &grads).expect("bench backward"));
        bwd.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (fwd_ms, bwd_ms) = (median(fwd), median(bwd));
    let frags = out.stats.fragments;
    let rate = |ms: f64| frags as f64 / (ms * 1e-3) / 1e6;
    let threads = rayon::current_num_threads();
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "width": w, "height": h, "gaussians": args.gaussians, "fragments": frags,
                "fwd_ms": fwd_ms, "bwd_ms": bwd_ms,
                "fwd_mfrag_per_s": rate(fwd_ms), "bwd_mfrag_per_s": rate(bwd_ms),
                "threads": threads,
            })
        );
    } else {
        println!(
            "{w}×{h}, {} Gaussians ({} visible, {} tile intersections), {frags} fragments \
             ({:.1} per pixel), {threads} threads",
            args.gaussians,
            out.stats.visible,
            out.stats.intersections,
            frags as f64 / f64::from(w * h)
        );
        println!(
            "forward  {fwd_ms:8.2} ms  {:8.1} M fragments/s",
            rate(fwd_ms)
        );
        println!(
            "backward {bwd_ms:8.2} ms  {:8.1} M fragments/s",
            rate(bwd_ms)
        );
    }
}
