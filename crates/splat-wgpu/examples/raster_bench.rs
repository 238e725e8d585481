//! The GPU rasterizer on splat-core's benchmark scene, printing splat-core's `raster_bench`
//! JSON schema so numbers from a real GPU sit beside the CPU's:
//!
//! ```text
//! cargo run --release -p splat-wgpu --example raster_bench -- --width 640 --height 480 --gaussians 200000 --json
//! ```
//! `fragments` is the CPU forward pass's evaluation count on the same scene (the GPU does not
//! count), so the two rates divide the same work. `bwd_ms` and `bwd_mfrag_per_s` are null until
//! the backward kernels exist. On lavapipe only correctness counts, never these times.

#[path = "../../splat-core/benches/scene.rs"]
mod scene;

use std::time::Instant;

use splat_core::{RenderOptions, render};
use splat_wgpu::Gpu;

fn value<T: std::str::FromStr>(args: &[String], flag: &str, default: T) -> Result<T, String> {
    match args.iter().position(|a| a == flag) {
        None => Ok(default),
        Some(i) => args
            .get(i + 1)
            .ok_or(format!("{flag} needs a value"))?
            .parse()
            .map_err(|_| format!("{flag}: not a valid value")),
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(a) = args.iter().find(|a| {
        a.starts_with("--")
            && ![
                "--width",
                "--height",
                "--gaussians",
                "--iters",
                "--seed",
                "--json",
            ]
            .contains(&a.as_str())
    }) {
        return Err(format!(
            "unknown argument '{a}' (usage: raster_bench [--width W] [--height H] [--gaussians N] [--iters K] [--seed S] [--json])"
        ));
    }
    let (w, h): (u32, u32) = (
        value(&args, "--width", 640)?,
        value(&args, "--height", 480)?,
    );
    let n: usize = value(&args, "--gaussians", 200_000)?;
    let iters: usize = value(&args, "--iters", 7)?;
    let seed: u64 = value(&args, "--seed", 1)?;
    if w == 0 || h == 0 || n == 0 || iters == 0 {
        return Err("width, height, gaussians and iters must be positive".into());
    }
    let (cloud, camera) = scene::bench_scene(w, h, n, seed);
    let opts = RenderOptions::default();
    let fragments = render(&cloud, &camera, &opts)
        .map_err(|e| e.to_string())?
        .stats
        .fragments;
    let gpu = Gpu::new().map_err(|e| e.to_string())?;
    gpu.render(&cloud, &camera, &opts)
        .map_err(|e| e.to_string())?;
    let mut times: Vec<f64> = (0..iters)
        .map(|_| {
            let t = Instant::now();
            gpu.render(&cloud, &camera, &opts)
                .map(|_| t.elapsed().as_secs_f64() * 1e3)
        })
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    times.sort_by(f64::total_cmp);
    let fwd_ms = times[times.len() / 2];
    let rate = fragments as f64 / (fwd_ms * 1e-3) / 1e6;
    if args.iter().any(|a| a == "--json") {
        println!(
            "{}",
            serde_json::json!({
                "width": w, "height": h, "gaussians": n, "fragments": fragments,
                "fwd_ms": fwd_ms, "bwd_ms": null,
                "fwd_mfrag_per_s": rate, "bwd_mfrag_per_s": null,
                "threads": null, "adapter": gpu.info.name,
            })
        );
    } else {
        println!(
            "{w}×{h}, {n} Gaussians on {} ({:?}): forward {fwd_ms:.2} ms, {rate:.1} M fragments/s (host binning included)",
            gpu.info.name, gpu.info.device_type
        );
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("{e}");
        std::process::exit(2);
    }
}
