//! How well the pipeline's own dynamic masks match the ground truth of synthetic sequences.
//!
//! ```text
//! cargo run --release -p pgslam --example mask_iou -- [--frames 60] [PRESET …]
//! ```
//! For each preset (default: walking_human, crowd, person_tracking, moving_box) a 320×240
//! sequence (seed 7) is written to a temporary folder and run at full resolution with the
//! default configuration. Per frame, the pipeline's mask is compared with the ground-truth
//! instance masks: IoU against all movers, and per class the fraction of that class's pixels
//! the mask covers (recall). Frame 0 is left out (there is no background to compare with yet).

use std::path::PathBuf;

use datasets::{OpenOptions, Sequence};
use perception::{Class, PrecomputedMasks, iou};
use pgslam::{Pipeline, PipelineConfig, Resolution};
use splat_core::{Image, Mask};
use synthetic::{ScenePreset, SynthConfig, write_sequence};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut presets) = (60usize, Vec::new());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--frames" => frames = args.next().ok_or("--frames needs a value")?.parse()?,
            p => presets.push(p.to_string()),
        }
    }
    if presets.is_empty() {
        presets = ["walking_human", "crowd", "person_tracking", "moving_box"]
            .map(String::from)
            .to_vec();
    }
    println!("| preset | frames | IoU (all movers) | person recall | item recall | masked |");
    println!("|---|---:|---:|---:|---:|---:|");
    for name in &presets {
        let preset: ScenePreset = name.parse()?;
        let row = measure(preset, frames)?;
        println!(
            "| {name} | {} | {:.3} | {} | {} | {:.1} % |",
            row.frames,
            row.iou,
            row.person.map_or("–".into(), |r| format!("{r:.3}")),
            row.item.map_or("–".into(), |r| format!("{r:.3}")),
            100.0 * row.masked
        );
    }
    Ok(())
}

/// Means over the compared frames.
struct Row {
    frames: usize,
    iou: f64,
    person: Option<f64>,
    item: Option<f64>,
    masked: f64,
}

fn measure(preset: ScenePreset, frames: usize) -> Result<Row, Box<dyn std::error::Error>> {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("pgslam-mask-iou-{preset:?}-{}", std::process::id()));
    let synth = SynthConfig {
        preset,
        frames,
        width: 320,
        height: 240,
        ..SynthConfig::default()
    };
    write_sequence(&synth, &dir, &mut |_| {})?;
    let seq = Sequence::open(&dir, &OpenOptions::default())?;
    let truth = PrecomputedMasks::open(&dir.join("masks"))?;
    let mut p = Pipeline::new(PipelineConfig {
        resolution: Resolution::Full,
        ..PipelineConfig::default()
    })?;
    let (mut ious, mut person, mut item, mut masked) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..seq.len() {
        let frame = seq.frame(i)?;
        let t = frame.timestamp_s;
        p.process(frame)?;
        let Some(mask) = p.latest_dynamic_mask().filter(|_| i > 0) else {
            continue;
        };
        let instances = truth.instances(t, 0.02)?;
        let of = |class: Option<Class>| -> Mask {
            let (w, h) = mask.size();
            let mut m = Image::new(w, h, false);
            for inst in instances
                .iter()
                .filter(|x| class.is_none_or(|c| x.class == c))
            {
                for (a, b) in m.as_mut_slice().iter_mut().zip(inst.mask.as_slice()) {
                    *a |= *b;
                }
            }
            m
        };
        ious.push(iou(mask, &of(None))?);
        for (class, out) in [(Class::Person, &mut person), (Class::Item, &mut item)] {
            let gt = of(Some(class));
            let n = gt.as_slice().iter().filter(|v| **v).count();
            if n > 0 {
                let hit = gt
                    .as_slice()
                    .iter()
                    .zip(mask.as_slice())
                    .filter(|(g, m)| **g && **m)
                    .count();
                out.push(hit as f64 / n as f64);
            }
        }
        masked.push(
            mask.as_slice().iter().filter(|v| **v).count() as f64 / mask.as_slice().len() as f64,
        );
    }
    std::fs::remove_dir_all(&dir)?;
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Ok(Row {
        frames: ious.len(),
        iou: mean(&ious).unwrap_or(0.0),
        person: mean(&person),
        item: mean(&item),
        masked: mean(&masked).unwrap_or(0.0),
    })
}
