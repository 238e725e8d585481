#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3};
use splat_core::Pose;

use super::*;

/// A TUM-layout folder (lists only; scoring loads no image) with a ground-truth circle.
fn fake_sequence(root: &Path, name: &str) -> Trajectory {
    let dir = root.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let mut gt = Trajectory::default();
    let mut rgb = String::new();
    for i in 0..200 {
        let t = 100.0 + i as f64 / 30.0;
        let a = i as f64 * 0.03;
        gt.push(
            t,
            Pose::try_new(
                DQuat::from_rotation_y(a),
                DVec3::new(a.cos(), 0.1 * a, a.sin()),
            )
            .unwrap(),
        );
        rgb += &format!("{t:.6} rgb/{i}.png\n");
    }
    std::fs::write(dir.join("rgb.txt"), &rgb).unwrap();
    std::fs::write(dir.join("depth.txt"), rgb.replace("rgb/", "depth/")).unwrap();
    gt.write_tum(&dir.join("groundtruth.txt")).unwrap();
    gt
}

#[test]
fn scores_estimates_and_writes_a_table_one_shaped_report() {
    let root = std::env::temp_dir().join(format!("pgslam-eval-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let datasets = root.join("datasets/tum");
    let est_dir = root.join("est");
    std::fs::create_dir_all(&est_dir).unwrap();
    for (k, name) in [
        "rgbd_dataset_freiburg3_walking_xyz",
        "rgbd_dataset_freiburg3_sitting_static",
    ]
    .iter()
    .enumerate()
    {
        let gt = fake_sequence(&datasets, name);
        // A rigidly moved estimate with a constant 1 cm · (k+1) offset along x in the camera
        // frame of every pose: alignment cannot remove it.
        let mut est = gt.clone();
        let offset = 0.01 * (k + 1) as f64;
        for p in &mut est.poses {
            p.translation += p.rotation * DVec3::new(offset, 0.0, 0.0);
        }
        est.write_tum(&est_dir.join(format!("{name}.txt"))).unwrap();
    }
    let args = EvalArgs {
        targets: vec!["tum".into()],
        sequences: vec!["walking_xyz".into(), "sitting_static".into()],
        dir: root.join("datasets"),
        est_dir: Some(est_dir),
        config: None,
        out: root.join("out"),
        align: AlignArg::Se3,
        assoc: AssocArg::Tum,
        max_diff: 0.02,
        ablation: false,
        sequence_masks: false,
    };
    run(&args).unwrap();
    let csv = std::fs::read_to_string(root.join("out/results.csv")).unwrap();
    assert!(csv.starts_with("sequence,pairs,rmse_cm"));
    assert!(
        csv.contains("rgbd_dataset_freiburg3_walking_xyz,200,"),
        "{csv}"
    );
    let table = std::fs::read_to_string(root.join("out/table.md")).unwrap();
    assert!(
        table.contains("| PG-SLAM (paper, Table I) | 6.8 | 2.9 | 0.72 | 0.39 |"),
        "{table}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("out/results.json")).unwrap())
            .unwrap();
    let rmse = json[0]["rmse_m"].as_f64().unwrap();
    // The body-frame offset rotates with the camera, so alignment removes only part of it.
    assert!(rmse > 0.001 && rmse <= 0.01 + 1e-9, "{rmse}");
    assert!(
        root.join("out/rgbd_dataset_freiburg3_walking_xyz/trajectory.txt")
            .is_file()
    );

    // A config file only applies to pipeline runs, not to scoring given estimates.
    let e = run(&EvalArgs {
        config: Some(root.join("c.toml")),
        ..args
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("--config"), "{e}");
}
