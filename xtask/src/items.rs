//! `cargo xtask items GT_OBJECTS GT_CAMERA RUN_DIR [--max-diff S] [--json]`: the error of every
//! item a run found (`RUN_DIR/objects/<id>.txt`) against the reference item it follows best
//! (`objects.txt` of a synthetic sequence: `timestamp id tx ty tz qx qy qz qw`), after an
//! alignment of the camera trajectories (`eval::item_error`): of their poses by default
//! (`eval::pose_alignment`), or of their positions as the ATE (`--camera-alignment positions`).
//! Beside it, the error relative to the camera (`eval::via_reference_camera`): the item as the
//! run's camera saw it, placed with the reference camera, so the camera's error is left out.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use datasets::Trajectory;
use eval::{
    AlignmentMode, Association, AteOptions, Similarity, ate, item_error, pose_alignment,
    via_reference_camera,
};

/// Arguments of `cargo xtask items`.
#[derive(Args)]
pub struct ItemsArgs {
    /// Reference items: `timestamp id tx ty tz qx qy qz qw` per line (`world_from_object`).
    gt_objects: PathBuf,
    /// Reference camera trajectory (TUM), for the alignment.
    gt_camera: PathBuf,
    /// The run folder (`trajectory.txt`, `objects/<id>.txt`).
    run: PathBuf,
    /// Largest timestamp difference of a pair, seconds.
    #[arg(long, default_value_t = 0.01)]
    max_diff: f64,
    /// How the camera trajectories are aligned: `poses` (positions and orientations) or
    /// `positions` (the ATE's alignment, loose in rotation on short or straight paths).
    #[arg(long, value_enum, default_value = "poses")]
    camera_alignment: CameraAlignment,
    /// One JSON line per item.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum CameraAlignment {
    Poses,
    Positions,
}

pub fn run(a: &ItemsArgs) -> anyhow::Result<()> {
    let opts = AteOptions {
        alignment: AlignmentMode::Se3,
        association: Association::Nearest,
        max_difference_s: a.max_diff,
        offset_s: 0.0,
    };
    let camera_gt = Trajectory::read_tum(&a.gt_camera)?;
    let camera_est = Trajectory::read_tum(&a.run.join("trajectory.txt"))?;
    let camera = match a.camera_alignment {
        CameraAlignment::Poses => pose_alignment(&camera_gt, &camera_est, &opts),
        CameraAlignment::Positions => ate(&camera_gt, &camera_est, &opts).map(|r| r.alignment),
    }
    .context("aligning the camera trajectories")?;
    let references = read_objects(&a.gt_objects)?;
    let dir = a.run.join("objects");
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir(&dir)
        .with_context(|| format!("{}: the run found no items", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "txt"))
        .filter_map(|p| Some((p.file_stem()?.to_str()?.parse().ok()?, p)))
        .collect();
    found.sort();
    for (id, path) in found {
        let estimate = Trajectory::read_tum(&path)?;
        // The reference this item follows: the lowest translation error.
        let best = references
            .iter()
            .filter_map(|(rid, r)| Some((*rid, item_error(r, &estimate, &camera, &opts).ok()?)))
            .min_by(|a, b| a.1.translation_rmse_m.total_cmp(&b.1.translation_rmse_m));
        let Some((rid, e)) = best else {
            println!("item {id}: no reference item overlaps it in time");
            continue;
        };
        // An item whose poses do not pair up with both cameras still gets its world error;
        // the reason stands where the relative one would.
        let relative = via_reference_camera(&estimate, &camera_est, &camera_gt, &opts)
            .and_then(|seen| item_error(&references[&rid], &seen, &Similarity::IDENTITY, &opts));
        if a.json {
            let relative = match &relative {
                Ok(r) => serde_json::json!({"pairs": r.pairs,
                    "translation_rmse_m": r.translation_rmse_m, "rotation_rmse_deg": r.rotation_rmse_deg}),
                Err(why) => serde_json::json!({"error": why.to_string()}),
            };
            println!(
                "{}",
                serde_json::json!({"item": id, "reference": rid, "pairs": e.pairs,
                    "translation_rmse_m": e.translation_rmse_m, "rotation_rmse_deg": e.rotation_rmse_deg,
                    "relative_to_camera": relative})
            );
        } else {
            let relative = match &relative {
                Ok(r) => format!(
                    "{:.2} cm, {:.2}°",
                    r.translation_rmse_m * 100.0,
                    r.rotation_rmse_deg
                ),
                Err(why) => format!("not measured ({why})"),
            };
            println!(
                "item {id} ~ reference {rid}: {} poses, translation RMSE {:.2} cm, rotation RMSE {:.2}°; relative to the camera {relative}",
                e.pairs,
                e.translation_rmse_m * 100.0,
                e.rotation_rmse_deg,
            );
        }
    }
    Ok(())
}

/// The reference trajectories of `objects.txt`, by id.
fn read_objects(path: &Path) -> anyhow::Result<BTreeMap<u32, Trajectory>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut by_id: BTreeMap<u32, String> = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut fields = line.split_whitespace();
        let (Some(t), Some(id)) = (fields.next(), fields.next()) else {
            bail!(
                "{}:{}: expected `timestamp id tx ty tz qx qy qz qw`",
                path.display(),
                n + 1
            );
        };
        let id: u32 = id
            .parse()
            .with_context(|| format!("{}:{}: item id {id:?}", path.display(), n + 1))?;
        let rest: Vec<&str> = fields.collect();
        let entry = by_id.entry(id).or_default();
        entry.push_str(&format!("{t} {}\n", rest.join(" ")));
    }
    by_id
        .into_iter()
        .map(|(id, text)| Ok((id, Trajectory::parse_tum(&text, path)?)))
        .collect()
}
