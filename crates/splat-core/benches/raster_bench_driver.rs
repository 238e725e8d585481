//! The body of both `raster_bench` examples (splat-core's CPU and splat-wgpu's GPU), so the
//! two print the same JSON for the same seeded scene: arguments, timing loop and output.
//!
//! One JSON line `{"width","height","gaussians","fragments","fwd_ms","bwd_ms",
//! "fwd_mfrag_per_s","bwd_mfrag_per_s", ...backend fields}`; times are medians over `--iters`
//! runs (default 7) after one warm-up. `fragments` is splat-core's count of (pixel, Gaussian)
//! blend evaluations on the scene, for every backend, so rates divide the same work.

use std::time::Instant;

use splat_core::{Image, ImageGrads, Rasterizer, RenderOptions, render};

#[path = "scene.rs"]
mod scene;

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

/// Parses the command line, times `raster` on the seeded scene and prints the result, with
/// `backend` (a JSON object) merged into the JSON line.
pub fn run(raster: &mut dyn Rasterizer, backend: serde_json::Value) -> Result<(), String> {
    let args = parse()?;
    let (cloud, camera) = scene::bench_scene(args.width, args.height, args.gaussians, args.seed);
    let opts = RenderOptions::default();
    let (w, h) = (args.width, args.height);
    let v_color = Image::new(w, h, [1e-3f32, -2e-3, 1.5e-3]);
    let v_depth = Image::new(w, h, 1e-3f32);
    let grads = ImageGrads {
        color: Some(&v_color),
        depth: Some(&v_depth),
        alpha: None,
    };
    let fail = |e: splat_core::Error| e.to_string();
    let reference = render(&cloud, &camera, &opts).map_err(fail)?;
    let out = raster.render(&cloud, &camera, &opts).map_err(fail)?;
    raster.backward(&out, &cloud, &grads).map_err(fail)?;

    let mut fwd = Vec::new();
    let mut bwd = Vec::new();
    for _ in 0..args.iters {
        let t = Instant::now();
        let out = raster.render(&cloud, &camera, &opts).map_err(fail)?;
        fwd.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        std::hint::black_box(raster.backward(&out, &cloud, &grads).map_err(fail)?);
        bwd.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (fwd_ms, bwd_ms) = (median(fwd), median(bwd));
    let frags = reference.stats.fragments;
    let rate = |ms: f64| frags as f64 / (ms * 1e-3) / 1e6;
    if args.json {
        let mut line = serde_json::json!({
            "width": w, "height": h, "gaussians": args.gaussians, "fragments": frags,
            "fwd_ms": fwd_ms, "bwd_ms": bwd_ms,
            "fwd_mfrag_per_s": rate(fwd_ms), "bwd_mfrag_per_s": rate(bwd_ms),
        });
        if let (Some(l), serde_json::Value::Object(b)) = (line.as_object_mut(), backend) {
            l.extend(b);
        }
        println!("{line}");
    } else {
        println!(
            "{w}×{h}, {} Gaussians ({} visible, {} tile intersections), {frags} fragments \
             ({:.1} per pixel), backend {} {backend}",
            args.gaussians,
            out.stats.visible,
            out.stats.intersections,
            frags as f64 / f64::from(w * h),
            raster.name(),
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
    Ok(())
}
