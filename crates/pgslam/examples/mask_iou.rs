//! How well the pipeline's own dynamic masks match the ground truth of synthetic sequences.
//!
//! ```text
//! cargo run --release -p pgslam --example mask_iou -- [--frames 60] [--config F.toml] [--per-frame F.csv] [PRESET …]
//! ```
//! For each preset (default: walking_human, crowd, person_tracking, moving_box) a 320×240
//! sequence (seed 7) is written to a temporary folder and run at full resolution with the
//! default configuration, or with `--config`'s (TOML over the defaults, as `pgslam run
//! --config`; its `resolution` is overridden). Per frame, the pipeline's mask is compared with
//! the ground-truth instance masks: IoU against all movers, and per class the fraction of that
//! class's pixels the mask covers (recall), and the IoU of the tracked person instances against
//! the persons.
//! Frame 0 is left out (there is no background to compare with yet). `--per-frame` writes every
//! frame's figures as CSV (`preset,frame,timestamp,iou,person_recall,item_recall,
//! person_instance_iou,masked`; empty where a class is absent).

use std::io::Write;

use std::path::PathBuf;

use datasets::{OpenOptions, Sequence};
use perception::{Class, PrecomputedMasks, iou};
use pgslam::{Pipeline, PipelineConfig, Resolution};
use splat_core::{Image, Mask};
use synthetic::{ScenePreset, SynthConfig, write_sequence};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut presets, mut csv) = (60usize, Vec::new(), None);
    let mut config = PipelineConfig::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--frames" => frames = args.next().ok_or("--frames needs a value")?.parse()?,
            "--config" => {
                let path = PathBuf::from(args.next().ok_or("--config needs a file")?);
                config = PipelineConfig::from_toml_file(&path)?;
            }
            "--per-frame" => {
                let path = PathBuf::from(args.next().ok_or("--per-frame needs a file")?);
                let mut f =
                    std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
                writeln!(
                    f,
                    "preset,frame,timestamp,iou,person_recall,item_recall,person_instance_iou,masked"
                )?;
                csv = Some(f);
            }
            p => presets.push(p.to_string()),
        }
    }
    if presets.is_empty() {
        presets = ["walking_human", "crowd", "person_tracking", "moving_box"]
            .map(String::from)
            .to_vec();
    }
    println!(
        "| preset | frames | IoU (all movers) | person recall | item recall | person instance IoU | masked |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let opt = |v: Option<f64>| v.map_or("–".into(), |r| format!("{r:.3}"));
    for name in &presets {
        let preset: ScenePreset = name.parse()?;
        let rows = measure(preset, frames, config)?;
        if let Some(f) = &mut csv {
            let cell = |v: Option<f64>| v.map_or(String::new(), |r| format!("{r:.4}"));
            for r in &rows {
                writeln!(
                    f,
                    "{name},{},{:.6},{:.4},{},{},{},{:.4}",
                    r.frame,
                    r.timestamp,
                    r.iou,
                    cell(r.person),
                    cell(r.item),
                    cell(r.person_instances),
                    r.masked
                )?;
            }
        }
        let mean = |f: fn(&FrameRow) -> Option<f64>| {
            let v: Vec<f64> = rows.iter().filter_map(f).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        println!(
            "| {name} | {} | {:.3} | {} | {} | {} | {:.1} % |",
            rows.len(),
            mean(|r| Some(r.iou)).unwrap_or(0.0),
            opt(mean(|r| r.person)),
            opt(mean(|r| r.item)),
            opt(mean(|r| r.person_instances)),
            100.0 * mean(|r| Some(r.masked)).unwrap_or(0.0)
        );
    }
    Ok(())
}

/// One compared frame.
struct FrameRow {
    frame: usize,
    timestamp: f64,
    /// IoU of the dynamic mask against all movers.
    iou: f64,
    /// Fraction of the persons' pixels the mask covers (`None`: no person in view).
    person: Option<f64>,
    /// … of the items' pixels.
    item: Option<f64>,
    /// IoU of the pipeline's person instances against the persons.
    person_instances: Option<f64>,
    /// Fraction of the frame marked dynamic.
    masked: f64,
}

fn measure(
    preset: ScenePreset,
    frames: usize,
    config: PipelineConfig,
) -> Result<Vec<FrameRow>, Box<dyn std::error::Error>> {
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
        ..config
    })?;
    let mut rows = Vec::new();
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
        let recall = |class: Class| -> Option<f64> {
            let gt = of(Some(class));
            let n = gt.as_slice().iter().filter(|v| **v).count();
            let hit = gt
                .as_slice()
                .iter()
                .zip(mask.as_slice())
                .filter(|(g, m)| **g && **m)
                .count();
            (n > 0).then(|| hit as f64 / n as f64)
        };
        let persons = of(Some(Class::Person));
        let person_instances = if persons.as_slice().iter().any(|v| *v) {
            let (w, h) = mask.size();
            let tracked = p
                .latest_instances()
                .filter(|t| t.class == Class::Person)
                .map(|t| &t.mask);
            Some(iou(&perception::union(tracked, w, h)?, &persons)?)
        } else {
            None
        };
        rows.push(FrameRow {
            frame: i,
            timestamp: t,
            iou: iou(mask, &of(None))?,
            person: recall(Class::Person),
            item: recall(Class::Item),
            person_instances,
            masked: mask.as_slice().iter().filter(|v| **v).count() as f64
                / mask.as_slice().len() as f64,
        });
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(rows)
}
