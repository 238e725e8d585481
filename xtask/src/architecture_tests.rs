//! `docs/architecture.md`'s layering table against `cargo metadata`: the dependencies it names
//! are the real ones and every crate depends only on crates above it; and the light crates
//! stay light (`cargo tree`).

#![allow(clippy::unwrap_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The standard output of `cargo ARGS…` run at the workspace root.
fn cargo(args: &[&str]) -> Vec<u8> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn metadata() -> serde_json::Value {
    let out = cargo(&[
        "metadata",
        "--format-version",
        "1",
        "--offline",
        "--no-deps",
    ]);
    serde_json::from_slice(&out).unwrap()
}

/// Workspace member → its normal (non-dev, non-build) dependencies that are members too.
fn member_deps(meta: &serde_json::Value) -> BTreeMap<String, BTreeSet<String>> {
    let members: BTreeSet<&str> = meta["workspace_members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    let packages: Vec<&serde_json::Value> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| members.contains(p["id"].as_str().unwrap()))
        .collect();
    let names: BTreeSet<String> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_string())
                .filter(|n| names.contains(n))
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

/// The table's rows in order: crate → the member names its "depends on" column mentions.
fn documented(names: &BTreeSet<String>) -> Vec<(String, BTreeSet<String>)> {
    let doc = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/architecture.md"),
    )
    .unwrap();
    doc.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let name = cells.get(1)?.strip_prefix('`')?.strip_suffix('`')?;
            let deps = cells
                .get(2)?
                .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
                .filter(|w| names.contains(*w))
                .map(str::to_string)
                .collect();
            Some((name.to_string(), deps))
        })
        .collect()
}

/// The crates `cargo build -p root` builds as normal dependencies (`cargo tree -e normal`,
/// which resolves features for `root` alone, as that build does).
fn tree(root: &str) -> BTreeSet<String> {
    let out = cargo(&[
        "tree",
        "--offline",
        "-e",
        "normal",
        "--prefix",
        "none",
        "-p",
        root,
    ]);
    String::from_utf8(out)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_layering_table_is_the_real_dependency_graph() {
    let meta = metadata();
    let real = member_deps(&meta);
    let names: BTreeSet<String> = real.keys().cloned().collect();
    let rows = documented(&names);
    let listed: BTreeSet<String> = rows.iter().map(|(n, _)| n.clone()).collect();
    assert_eq!(listed, names, "every member has exactly one row");
    for (i, (name, deps)) in rows.iter().enumerate() {
        assert_eq!(deps, &real[name], "{name}: documented vs cargo metadata");
        let above: BTreeSet<&String> = rows[..i].iter().map(|(n, _)| n).collect();
        for d in deps {
            assert!(
                above.contains(d),
                "{name} climbs up to {d}, which comes later"
            );
        }
    }
}

#[test]
fn light_crates_stay_light() {
    let xtask = tree("xtask");
    for heavy in ["wgpu", "pgslam", "synthetic", "smpl", "flow", "ort", "mcap"] {
        assert!(!xtask.contains(heavy), "xtask pulls in {heavy}");
    }
    let eval = tree("eval");
    assert!(!eval.contains("smpl") && !eval.contains("flow"), "{eval:?}");
    let pipeline = tree("pgslam");
    for cli in ["clap", "anyhow", "indicatif"] {
        assert!(
            !pipeline.contains(cli),
            "the pipeline library pulls in {cli}"
        );
    }
}
