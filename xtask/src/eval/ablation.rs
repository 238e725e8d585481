//! `cargo xtask eval … --ablation`: every sequence run under the full method and with each
//! of its parts switched off, scored like Table I, and written as tables shaped like the
//! paper's ablations (Tables II, III and V, and one for stage 2, which the paper does not
//! ablate), with the paper's per-dataset numbers beside ours.
//!
//! Each variant is the `--config` file (or the defaults) with these keys set:
//! `tracking.stage_two`, `tracking.flow_constraint`, `tracking.foreground` and
//! `mapping.align.enabled`. The paper's Table IV (human scale regularisation, human ATE on
//! NeuMan) is not among them: `docs/humans.md` has that ablation.

use std::path::Path;

use anyhow::Context;

use super::paper;

/// One configuration of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// Folder and column name.
    pub name: &'static str,
    /// `(TOML table path, key, value)` set over the base configuration.
    pub set: [(&'static str, &'static str, bool); 4],
}

const fn variant(
    name: &'static str,
    stage_two: bool,
    flow: bool,
    fg: bool,
    align: bool,
) -> Variant {
    Variant {
        name,
        set: [
            ("tracking", "stage_two", stage_two),
            ("tracking", "flow_constraint", flow),
            ("tracking", "foreground", fg),
            ("mapping.align", "enabled", align),
        ],
    }
}

/// The full method, then each part off.
pub const VARIANTS: [Variant; 5] = [
    variant("full", true, true, true, true),
    variant("no_flow_constraint", true, false, true, true),
    variant("no_foreground", true, true, false, true),
    variant("no_stage_two", false, true, true, true),
    variant("no_map_correction", true, true, true, false),
];

/// A table of the study: the variant without the part, against the full method.
struct Study {
    title: &'static str,
    without: &'static str,
    paper: &'static [paper::AblationRow],
}

const STUDIES: [Study; 4] = [
    Study {
        title: "Table II: the geometric (optical-flow) constraint",
        without: "no_flow_constraint",
        paper: &paper::TABLE_II,
    },
    Study {
        title: "Table III: localisation using the dynamic foreground",
        without: "no_foreground",
        paper: &paper::TABLE_III,
    },
    Study {
        title: "Stage 2 (eq. 14; not ablated in the paper)",
        without: "no_stage_two",
        paper: &[],
    },
    Study {
        title: "Table V: optimisation between neighbouring local maps",
        without: "no_map_correction",
        paper: &paper::TABLE_V,
    },
];

/// The configuration text of `v` over `base` (a pgslam TOML, empty for the defaults).
///
/// # Errors
/// A base that is not TOML, or whose section in the way is not a table.
pub fn config_text(base: &str, v: &Variant) -> anyhow::Result<String> {
    let mut doc: toml::Table = toml::from_str(base).context("the base configuration")?;
    for (path, key, value) in v.set {
        let mut table = &mut doc;
        for part in path.split('.') {
            table = table
                .entry(part)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .with_context(|| format!("`{part}` in the base configuration is not a table"))?;
        }
        table.insert(key.to_string(), toml::Value::Boolean(value));
    }
    Ok(toml::to_string(&doc)?)
}

/// Writes each variant's configuration under `dir` and returns their paths, in
/// [`VARIANTS`]' order.
///
/// # Errors
/// An unreadable base, or a folder that cannot be written.
pub fn write_configs(base: Option<&Path>, dir: &Path) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let text = match base {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
        }
        None => String::new(),
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    VARIANTS
        .iter()
        .map(|v| {
            let path = dir.join(format!("{}.toml", v.name));
            std::fs::write(&path, config_text(&text, v)?)
                .with_context(|| format!("writing {}", path.display()))?;
            Ok(path)
        })
        .collect()
}

/// One sequence's ATE (RMSE, SD; metres) under every variant, in [`VARIANTS`]' order.
pub struct SequenceResults {
    /// The sequence's folder name.
    pub name: String,
    /// `(rmse_m, sd_m)` per variant.
    pub ate_m: Vec<(f64, f64)>,
}

/// The study's tables in markdown: per table, one row per sequence (without, with), then the
/// paper's rows of the datasets the sequences belong to.
pub fn markdown(results: &[SequenceResults]) -> String {
    let index = |name: &str| VARIANTS.iter().position(|v| v.name == name);
    let mut out = String::from(
        "Camera ATE, cm (TUM evaluate_ate.py semantics); \"with\" is the full method.\n",
    );
    for s in &STUDIES {
        let (Some(w), Some(full)) = (index(s.without), index("full")) else {
            continue;
        };
        out += &format!(
            "\n### {}\n\n| sequence | without RMSE | SD | with RMSE | SD |\n|---|---:|---:|---:|---:|\n",
            s.title
        );
        for r in results {
            let (a, b) = (r.ate_m[w], r.ate_m[full]);
            out += &format!(
                "| {} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
                r.name,
                100.0 * a.0,
                100.0 * a.1,
                100.0 * b.0,
                100.0 * b.1
            );
        }
        let datasets: Vec<&str> = results
            .iter()
            .filter_map(|r| paper::dataset_of(&r.name))
            .collect();
        for (dataset, without, with) in s.paper.iter().filter(|p| datasets.contains(&p.0)) {
            // `{:?}` keeps the paper's "8.0" a decimal.
            out += &format!(
                "| PG-SLAM (paper), {dataset} | {:?} | {:?} | {:?} | {:?} |\n",
                without.0, without.1, with.0, with.1
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn each_variant_sets_its_switches_over_the_base() {
        let base = "resolution = \"half\"\n[tracking]\npyramid_levels = 4\nstage_two = false\n";
        for v in &VARIANTS {
            let doc: toml::Table = toml::from_str(&config_text(base, v).unwrap()).unwrap();
            assert_eq!(doc["resolution"].as_str(), Some("half"), "{}", v.name);
            let tracking = doc["tracking"].as_table().unwrap();
            assert_eq!(tracking["pyramid_levels"].as_integer(), Some(4));
            for (path, key, value) in v.set {
                let table = path.split('.').fold(&doc, |t, p| t[p].as_table().unwrap());
                assert_eq!(table[key].as_bool(), Some(value), "{} {path}.{key}", v.name);
            }
        }
        // Exactly one part is off in each variant but the full method.
        let full = VARIANTS[0].set;
        for v in &VARIANTS[1..] {
            let off = v.set.iter().zip(&full).filter(|(a, b)| a != b).count();
            assert_eq!(off, 1, "{}", v.name);
        }
        assert!(config_text("[tracking\n", &VARIANTS[0]).is_err());
        assert!(config_text("tracking = 3\n", &VARIANTS[0]).is_err());
    }

    #[test]
    fn the_tables_put_the_papers_dataset_rows_beside_ours() {
        let results = vec![
            SequenceResults {
                name: "rgbd_bonn_crowd".to_string(),
                ate_m: vec![
                    (0.05, 0.02),
                    (0.06, 0.021),
                    (0.07, 0.03),
                    (0.08, 0.04),
                    (0.09, 0.05),
                ],
            },
            SequenceResults {
                name: "crowd".to_string(),
                ate_m: vec![(0.01, 0.005); 5],
            },
        ];
        let md = markdown(&results);
        assert!(
            md.contains("| rgbd_bonn_crowd | 6.00 | 2.10 | 5.00 | 2.00 |"),
            "{md}"
        );
        assert!(
            md.contains("| rgbd_bonn_crowd | 8.00 | 4.00 | 5.00 | 2.00 |"),
            "{md}"
        );
        assert!(md.contains("| crowd | 1.00 | 0.50 | 1.00 | 0.50 |"), "{md}");
        assert!(
            md.contains("| PG-SLAM (paper), Bonn | 8.0 | 3.1 | 4.8 | 1.6 |"),
            "{md}"
        );
        assert!(
            md.contains("| PG-SLAM (paper), Bonn | 6.6 | 2.4 | 6.5 | 2.2 |"),
            "{md}"
        );
        assert!(!md.contains("TUM |"), "no TUM sequence, no TUM row: {md}");
        assert_eq!(md.matches("### ").count(), 4);
    }
}
