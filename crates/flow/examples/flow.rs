//! Optical flow between two images:
//! `cargo run --release -p flow --example flow -- A.png B.png OUT.flo [--preset medium]
//! [--viz OUT.png] [--consistency]`.

use std::path::PathBuf;
use std::time::Instant;

use datasets::read_rgb;
use flow::{ConsistencyConfig, Dis, OpticalFlow, Preset, flo, forward_backward, viz};

/// Optical flow between two images (DIS).
#[derive(clap::Parser)]
struct Args {
    /// First image (PNG/JPEG, 8 or 16 bit).
    a: PathBuf,
    /// Second image, same size.
    b: PathBuf,
    /// Output Middlebury .flo file.
    out: PathBuf,
    /// ultrafast, fast, medium or accurate.
    #[arg(long, default_value = "medium")]
    preset: Preset,
    /// Also write the colour-coded flow as a PNG.
    #[arg(long)]
    viz: Option<PathBuf>,
    /// Mark pixels failing the forward-backward check invalid (black in --viz).
    #[arg(long)]
    consistency: bool,
    /// Use a flow network exported to the ONNX contract (e.g. by models/export_raft.py)
    /// instead of DIS; needs `--features onnx` and ORT_DYLIB_PATH.
    #[arg(long)]
    onnx: Option<PathBuf>,
}

/// The method the arguments ask for.
fn method(args: &Args) -> anyhow::Result<Box<dyn OpticalFlow>> {
    match &args.onnx {
        None => Ok(Box::new(Dis::new(args.preset))),
        #[cfg(feature = "onnx")]
        Some(model) => Ok(Box::new(flow::raft::OnnxFlow::load_with_env_runtime(
            model,
        )?)),
        #[cfg(not(feature = "onnx"))]
        Some(_) => anyhow::bail!("--onnx needs the example built with `--features onnx`"),
    }
}

fn main() -> anyhow::Result<()> {
    let args = <Args as clap::Parser>::parse();
    let (a, b) = (read_rgb(&args.a)?, read_rgb(&args.b)?);
    let method = method(&args)?;
    let t = Instant::now();
    let field = if args.consistency {
        forward_backward(method.as_ref(), &a, &b, &ConsistencyConfig::default())?
    } else {
        method.flow(&a, &b)?
    };
    let ms = t.elapsed().as_secs_f64() * 1e3;
    flo::write_flo(&args.out, &field)?;
    if let Some(v) = &args.viz {
        viz::write_png(v, &field)?;
    }
    let valid = field.confidences().iter().filter(|c| **c > 0.0).count();
    println!(
        "{}×{} flow ({}) in {ms:.1} ms, {:.1} % of pixels valid → {}",
        field.width(),
        field.height(),
        args.onnx
            .as_ref()
            .map_or(format!("DIS {:?}", args.preset), |m| m
                .display()
                .to_string()),
        100.0 * valid as f64 / field.uv().len() as f64,
        args.out.display()
    );
    Ok(())
}
