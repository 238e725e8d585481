//! Person instance masks of one image, for outside checks:
//!
//! ```text
//! cargo run --release -p perception --example segment -- RGB.png [--depth D.png] [--depth-scale 5000] [--fy 525] --out MASK.png
//! ```
//! MASK.png holds one id per pixel (0 = none, 1… = persons, highest detector score first; 8-bit, or 16-bit
//! beyond 255 persons). One line per person and the masked fraction go to stdout, and the timing to stderr. Depth is a
//! 16-bit PNG in units of 1/`--depth-scale` m (TUM: 5000), 0 = invalid; `--fy` is the focal
//! length in pixels that sizes masks in metres (TUM's nominal 525 by default).

use std::path::PathBuf;
use std::time::Instant;

use perception::{PersonConfig, PersonDetector, id_image};

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut rgb_path = None;
    let (mut depth, mut scale, mut fy, mut out) = (None, 5000.0f32, 525.0f32, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |flag: &str| it.next().cloned().ok_or(format!("{flag} needs a value"));
        match a.as_str() {
            "--depth" => depth = Some(PathBuf::from(value("--depth")?)),
            "--depth-scale" => {
                scale = value("--depth-scale")?
                    .parse()
                    .map_err(|_| "--depth-scale: not a number".to_string())?
            }
            "--fy" => {
                fy = value("--fy")?
                    .parse()
                    .map_err(|_| "--fy: not a number".to_string())?
            }
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => rgb_path = Some(PathBuf::from(s)),
        }
    }
    let usage = "usage: segment RGB.png [--depth D.png] [--depth-scale S] [--fy F] --out MASK.png";
    let (rgb_path, out) = (rgb_path.ok_or(usage)?, out.ok_or(usage)?);
    if !(scale > 0.0) {
        return Err("--depth-scale must be positive".into());
    }
    let rgb = datasets::read_rgb(&rgb_path).map_err(|e| e.to_string())?;
    let depth = depth
        .map(|p| datasets::read_depth(&p, scale).map_err(|e| e.to_string()))
        .transpose()?;
    let detector =
        PersonDetector::load_default(PersonConfig::default()).map_err(|e| e.to_string())?;
    let (w, h) = rgb.size();
    let k =
        splat_core::Intrinsics::try_new(fy, fy, 0.5 * w as f32 - 0.5, 0.5 * h as f32 - 0.5, w, h)
            .map_err(|e| e.to_string())?;
    let t = Instant::now();
    let det = detector
        .detect(&rgb, depth.as_ref().map(|d| (d, &k)))
        .map_err(|e| e.to_string())?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let instances: Vec<_> = det.persons.iter().map(|p| p.instance.clone()).collect();
    let ids = id_image(&instances, rgb.width(), rgb.height()).map_err(|e| e.to_string())?;
    let saved = if instances.len() <= 255 {
        let v: Vec<u8> = ids.as_slice().iter().map(|&i| i as u8).collect();
        image::GrayImage::from_raw(w, h, v).map(|g| g.save(&out))
    } else {
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, ids.into_vec())
            .map(|g| g.save(&out))
    };
    saved
        .ok_or("mask buffer size")?
        .map_err(|e| format!("{}: {e}", out.display()))?;
    for (k, p) in det.persons.iter().enumerate() {
        println!(
            "person {}: {} px, box {:?}, detector score {:.3}, pose presence {}, root {}",
            k + 1,
            p.instance.area(),
            p.instance.bbox(),
            p.detection.score,
            p.landmarks
                .as_ref()
                .map_or("-".into(), |l| format!("{:.3}", l.pose_presence)),
            p.landmarks
                .as_ref()
                .map_or("-".into(), |l| format!("{:?}", l.root_2d())),
        );
    }
    let masked: usize = instances.iter().map(perception::Instance::area).sum();
    println!(
        "masked {:.2} % of the pixels",
        100.0 * masked as f64 / f64::from(w * h)
    );
    eprintln!(
        "{} persons ({} candidates rejected) in {ms:.1} ms → {}",
        det.persons.len(),
        det.rejected.len(),
        out.display()
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("{e}");
        std::process::exit(2);
    }
}
