//! BlazePose landmarks of the persons in one image, for outside checks:
//!
//! ```text
//! cargo run --release -p perception --example landmarks -- RGB.png [--box x0,y0,x1,y1] [--json]
//! ```
//! Without `--box`, persons are found by the person detector (as `segment` does) and each
//! one's box is cropped. `--json` prints one JSON array of poses: `image` (pixels), `z`,
//! `visibility`, `presence`, `world` (metres, hip-centred), `pose_presence`, `root_2d`, `crop`.

use std::path::PathBuf;

use perception::landmarks::crop_for_box;
use perception::{BodyLandmarks, PersonConfig, PersonDetector};

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut rgb_path, mut bbox, mut json) = (None, None, false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--json" => json = true,
            "--box" => {
                let v = it.next().ok_or("--box needs x0,y0,x1,y1")?;
                let n: Vec<u32> = v
                    .split(',')
                    .map(|s| {
                        s.trim()
                            .parse()
                            .map_err(|_| format!("--box: '{s}' is not a pixel"))
                    })
                    .collect::<Result<_, _>>()?;
                let [x0, y0, x1, y1] = n[..] else {
                    return Err("--box needs four numbers x0,y0,x1,y1".into());
                };
                if x1 < x0 || y1 < y0 {
                    return Err("--box: x1 < x0 or y1 < y0".into());
                }
                bbox = Some([x0, y0, x1, y1]);
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => rgb_path = Some(PathBuf::from(s)),
        }
    }
    let rgb_path = rgb_path.ok_or("usage: landmarks RGB.png [--box x0,y0,x1,y1] [--json]")?;
    let rgb = datasets::read_rgb(&rgb_path).map_err(|e| e.to_string())?;
    let detector =
        PersonDetector::load_default(PersonConfig::default()).map_err(|e| e.to_string())?;
    let poses: Vec<BodyLandmarks> = match bbox {
        Some(b) => vec![
            detector
                .landmarker()
                .detect(&rgb, crop_for_box(b))
                .map_err(|e| e.to_string())?,
        ],
        None => detector
            .detect(&rgb, None)
            .map_err(|e| e.to_string())?
            .persons
            .into_iter()
            .filter_map(|p| p.landmarks)
            .collect(),
    };
    if json {
        let out: Vec<serde_json::Value> = poses
            .iter()
            .map(|p| {
                let mut v = serde_json::to_value(p).unwrap_or_default();
                v["root_2d"] = serde_json::json!(p.root_2d());
                v
            })
            .collect();
        println!("{}", serde_json::Value::Array(out));
    } else {
        for (k, p) in poses.iter().enumerate() {
            println!(
                "pose {k}: presence {:.3}, root {:?}, nose {:?}, hips {:?} {:?}",
                p.pose_presence,
                p.root_2d(),
                p.image[0],
                p.image[23],
                p.image[24]
            );
        }
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("{e}");
        std::process::exit(2);
    }
}
