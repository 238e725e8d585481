//! `cargo xtask eval <tum|bonn|neuman|DIR…> [--sequences …] [--est-dir DIR] [--out DIR]`
//!
//! Scores camera trajectories per sequence and writes `results.csv`, `results.json` and a
//! markdown table shaped like the paper's Table I (RMSE and SD in cm, average), with the
//! paper's PG-SLAM numbers beside ours. ATE follows TUM's `evaluate_ate.py`, as the dynamic
//! SLAM papers report it: one-to-one association within 0.02 s, SE(3) alignment.
//!
//! The estimates come from running the release `pgslam` binary on each sequence (with
//! `--config`; its results land in `<out>/<sequence>/`), or from `--est-dir`:
//! `<est-dir>/<sequence>.txt` or `<est-dir>/<sequence>/trajectory.txt`. Both score with the
//! same convention, `eval::AteOptions::TUM` unless the options below change it.

mod ablation;
mod paper;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use datasets::{OpenOptions, Sequence, Trajectory};
use eval::{AteOptions, ate};

use crate::ate::{AlignArg, AssocArg};
use crate::download::{BONN_SEQUENCES, DatasetArg, NEUMAN_SEQUENCES, TUM_SEQUENCES};

/// Arguments of `cargo xtask eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// `tum`, `bonn`, `neuman` (the Table-I sets under `--dir`), or sequence folders.
    #[arg(required = true)]
    targets: Vec<String>,
    /// Comma-separated subset of a dataset's sequences.
    #[arg(long, value_delimiter = ',')]
    sequences: Vec<String>,
    /// Where `cargo xtask download` put the datasets.
    #[arg(long, default_value = "datasets")]
    dir: PathBuf,
    /// Folder of estimated trajectories to score (TUM format); without it pgslam runs on each
    /// sequence.
    #[arg(long)]
    est_dir: Option<PathBuf>,
    /// pgslam configuration (TOML) for the runs.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where the results go.
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
    /// AlignmentMode.
    #[arg(long, value_enum, default_value = "se3")]
    align: AlignArg,
    /// Timestamp association (TUM's one-to-one by default).
    #[arg(long, value_enum, default_value = "tum")]
    assoc: AssocArg,
    /// Largest timestamp difference of a pair, seconds.
    #[arg(long, default_value_t = 0.02)]
    max_diff: f64,
    /// Runs each sequence under the full method and with each part off (stage 2, the flow
    /// constraint, the foreground in tracking, the local-map correction) over `--config`,
    /// and writes `ablation.md` (tables shaped like the paper's Tables II, III and V) and
    /// `ablation.json`.
    #[arg(long)]
    ablation: bool,
    /// Gives each run the sequence's own `masks/` folder (`pgslam run --masks`): the
    /// synthetic sequences' exact instance masks, to judge what follows the masks apart
    /// from the masks' errors.
    #[arg(long)]
    sequence_masks: bool,
}

/// One scored sequence.
struct Row {
    name: String,
    pairs: usize,
    rmse_m: f64,
    sd_m: f64,
    paper_cm: Option<(f64, f64)>,
}

fn sequence_dirs(a: &EvalArgs) -> anyhow::Result<Vec<PathBuf>> {
    let named = |d: DatasetArg,
                 sub: &str,
                 all: &[&str],
                 folder: &dyn Fn(&str) -> String|
     -> anyhow::Result<Vec<PathBuf>> {
        let chosen: Vec<String> = if a.sequences.is_empty() {
            all.iter().map(|s| (*s).to_string()).collect()
        } else {
            a.sequences.clone()
        };
        // Validates the names against the set.
        crate::download::sources(d, &chosen)?;
        Ok(chosen
            .iter()
            .map(|s| a.dir.join(sub).join(folder(s.trim_start_matches("fr3/"))))
            .collect())
    };
    let mut dirs = Vec::new();
    for t in &a.targets {
        match t.as_str() {
            "tum" => dirs.extend(named(DatasetArg::Tum, "tum", &TUM_SEQUENCES, &|s| {
                format!("rgbd_dataset_freiburg3_{s}")
            })?),
            "bonn" => dirs.extend(named(DatasetArg::Bonn, "bonn", &BONN_SEQUENCES, &|s| {
                format!("rgbd_bonn_{s}")
            })?),
            "neuman" => dirs.extend(named(
                DatasetArg::Neuman,
                "neuman",
                &NEUMAN_SEQUENCES,
                &|s| s.to_string(),
            )?),
            "synthetic" => bail!(
                "synthetic sequences have no fixed set: write them with `cargo xtask synth \
                 --preset P --out DIR` and pass their folders"
            ),
            dir => dirs.push(PathBuf::from(dir)),
        }
    }
    Ok(dirs)
}

fn estimate_for(est_dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let candidates = [
        est_dir.join(format!("{name}.txt")),
        est_dir.join(name).join("trajectory.txt"),
    ];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .with_context(|| {
            format!(
                "no estimate for {name}: looked for {} and {}",
                candidates[0].display(),
                candidates[1].display()
            )
        })
}

pub fn run(a: &EvalArgs) -> anyhow::Result<()> {
    if let (Some(c), Some(_)) = (&a.config, &a.est_dir) {
        bail!(
            "--config {} applies to pipeline runs, which --est-dir scoring does not do",
            c.display()
        );
    }
    let opts = AteOptions {
        alignment: a.align.into(),
        association: a.assoc.into(),
        max_difference_s: a.max_diff,
        offset_s: 0.0,
    };
    if a.ablation {
        return run_ablation(a, &opts);
    }
    let mut rows = Vec::new();
    for dir in sequence_dirs(a)? {
        let (seq, gt) = open_with_groundtruth(&dir)?;
        let gt = &gt;
        let run_dir = a.out.join(&seq.name);
        let est = match &a.est_dir {
            Some(est_dir) => {
                let est = Trajectory::read_tum(&estimate_for(est_dir, &seq.name)?)?;
                std::fs::create_dir_all(&run_dir)
                    .with_context(|| format!("creating {}", run_dir.display()))?;
                est.write_tum(&run_dir.join("trajectory.txt"))?;
                est
            }
            None => run_pipeline(&dir, &run_dir, a.config.as_deref(), a.sequence_masks)?,
        };
        let r = ate(gt, &est, &opts)
            .with_context(|| format!("ATE of the estimate for {}", seq.name))?;
        eprintln!(
            "{}: {} pairs, ATE RMSE {:.2} cm, SD {:.2} cm",
            seq.name,
            r.stats.pairs,
            100.0 * r.stats.rmse,
            100.0 * r.stats.std
        );
        rows.push(Row {
            paper_cm: paper::lookup(&seq.name),
            name: seq.name.clone(),
            pairs: r.stats.pairs,
            rmse_m: r.stats.rmse,
            sd_m: r.stats.std,
        });
    }
    write_results(&a.out, &rows)?;
    println!("{}", markdown(&rows));
    Ok(())
}

/// The sequence in `dir` and its ground truth.
fn open_with_groundtruth(dir: &Path) -> anyhow::Result<(Sequence, Trajectory)> {
    let seq = Sequence::open(dir, &OpenOptions::default()).with_context(|| {
        format!(
            "opening {} (download it with `cargo xtask download`)",
            dir.display()
        )
    })?;
    let gt = seq
        .groundtruth
        .clone()
        .with_context(|| format!("{}: no ground truth", dir.display()))?;
    Ok((seq, gt))
}

/// `--ablation`: every sequence under every [`ablation::VARIANTS`] configuration, each run
/// into `<out>/<variant>/<sequence>/`.
fn run_ablation(a: &EvalArgs, opts: &AteOptions) -> anyhow::Result<()> {
    if a.est_dir.is_some() {
        bail!("--ablation runs the pipeline, which --est-dir scoring does not do");
    }
    let configs = ablation::write_configs(a.config.as_deref(), &a.out.join("configs"))?;
    let mut results = Vec::new();
    for dir in sequence_dirs(a)? {
        let (seq, gt) = open_with_groundtruth(&dir)?;
        let mut ate_m = Vec::new();
        for (v, config) in ablation::VARIANTS.iter().zip(&configs) {
            let out = a.out.join(v.name).join(&seq.name);
            let est = run_pipeline(&dir, &out, Some(config), a.sequence_masks)?;
            let r = ate(&gt, &est, opts)
                .with_context(|| format!("ATE of {} under {}", seq.name, v.name))?;
            eprintln!(
                "{} {}: ATE RMSE {:.2} cm, SD {:.2} cm",
                seq.name,
                v.name,
                100.0 * r.stats.rmse,
                100.0 * r.stats.std
            );
            ate_m.push((r.stats.rmse, r.stats.std));
        }
        results.push(ablation::SequenceResults {
            name: seq.name.clone(),
            ate_m,
        });
    }
    let json: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let variants: serde_json::Map<String, serde_json::Value> = ablation::VARIANTS
                .iter()
                .zip(&r.ate_m)
                .map(|(v, (rmse, sd))| {
                    (
                        v.name.to_string(),
                        serde_json::json!({"rmse_m": rmse, "sd_m": sd}),
                    )
                })
                .collect();
            serde_json::json!({"sequence": r.name, "variants": variants})
        })
        .collect();
    std::fs::write(
        a.out.join("ablation.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    let table = ablation::markdown(&results);
    std::fs::write(a.out.join("ablation.md"), &table)?;
    println!("{table}");
    Ok(())
}

/// Runs the `pgslam` binary on every frame of the sequence in `dir`, its results into `out`,
/// and returns its trajectory.
fn run_pipeline(
    dir: &Path,
    out: &Path,
    config: Option<&Path>,
    sequence_masks: bool,
) -> anyhow::Result<Trajectory> {
    let masks = dir.join("masks");
    let mut args = vec![
        "run".as_ref(),
        dir.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        // out/eval/<seq>/ is the harness's own folder, rewritten by every evaluation.
        "--force".as_ref(),
    ];
    if let Some(c) = config {
        args.extend(["--config".as_ref(), c.as_os_str()]);
    }
    if sequence_masks {
        if !masks.is_dir() {
            bail!("--sequence-masks: {} has no masks/ folder", dir.display());
        }
        args.extend(["--masks".as_ref(), masks.as_os_str()]);
    }
    crate::pgslam_bin::run(args)?;
    Ok(Trajectory::read_tum(&out.join("trajectory.txt"))?)
}

fn write_results(out: &Path, rows: &[Row]) -> anyhow::Result<()> {
    std::fs::create_dir_all(out)?;
    let mut csv = String::from("sequence,pairs,rmse_cm,sd_cm,paper_rmse_cm,paper_sd_cm\n");
    for r in rows {
        let (pr, ps) = r.paper_cm.map_or((String::new(), String::new()), |(a, b)| {
            (a.to_string(), b.to_string())
        });
        csv += &format!(
            "{},{},{:.4},{:.4},{pr},{ps}\n",
            r.name,
            r.pairs,
            100.0 * r.rmse_m,
            100.0 * r.sd_m
        );
    }
    std::fs::write(out.join("results.csv"), csv)?;
    let json: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "sequence": r.name, "pairs": r.pairs, "rmse_m": r.rmse_m, "sd_m": r.sd_m,
                "paper_rmse_cm": r.paper_cm.map(|p| p.0), "paper_sd_cm": r.paper_cm.map(|p| p.1),
            })
        })
        .collect();
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    std::fs::write(out.join("table.md"), markdown(rows))?;
    Ok(())
}

/// Table-I-shaped markdown: one column pair (RMSE, SD in cm) per sequence, then the average.
fn markdown(rows: &[Row]) -> String {
    let mut head = String::from("| method |");
    let mut rule = String::from("|---|");
    for r in rows {
        head += &format!(" {} RMSE | SD |", r.name);
        rule += "---:|---:|";
    }
    head += " Average RMSE | SD |";
    rule += "---:|---:|";
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let mut ours = String::from("| pgslam (this run) |");
    for r in rows {
        ours += &format!(" {:.2} | {:.2} |", 100.0 * r.rmse_m, 100.0 * r.sd_m);
    }
    let rm: Vec<f64> = rows.iter().map(|r| 100.0 * r.rmse_m).collect();
    let sd: Vec<f64> = rows.iter().map(|r| 100.0 * r.sd_m).collect();
    ours += &format!(" {:.2} | {:.2} |", avg(&rm), avg(&sd));
    let mut paper = String::from("| PG-SLAM (paper, Table I) |");
    for r in rows {
        paper += &r
            .paper_cm
            .map_or(" – | – |".to_string(), |(a, b)| format!(" {a} | {b} |"));
    }
    let all_known: Option<Vec<(f64, f64)>> = rows.iter().map(|r| r.paper_cm).collect();
    paper += &match all_known {
        Some(v) if !v.is_empty() => {
            let (a, b): (Vec<f64>, Vec<f64>) = v.into_iter().unzip();
            format!(" {:.2} | {:.2} |", avg(&a), avg(&b))
        }
        _ => " – | – |".to_string(),
    };
    format!(
        "ATE of the camera trajectory, cm (TUM evaluate_ate.py semantics).\n\n{head}\n{rule}\n{ours}\n{paper}\n"
    )
}

#[cfg(test)]
mod tests;
