//! LBS against hand-computed answers, the `.npz` loader on files the tests write.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use glam::{DMat3, DVec3};
use smpl::npy::{Array, write_npz};
use smpl::rotation::axis_angle_to_matrix;
use smpl::{BodyModel, BodyPose, open_body};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pgslam-smpl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Two joints (root at the origin, child at (0, 1, 0) regressed from vertices 0 and 1), one
/// shape direction (+x on vertex 2) and one pose blend shape (vertex 2 moves by +z times the
/// first entry of R₁ − I).
fn tiny() -> BodyModel {
    let template = vec![
        DVec3::new(-0.5, 1.0, 0.0),
        DVec3::new(0.5, 1.0, 0.0),
        DVec3::new(0.0, 2.0, 0.0),
        DVec3::new(0.0, -1.0, 0.0),
    ];
    let mut shape_dirs = vec![0.0; 4 * 3];
    shape_dirs[2 * 3] = 1.0; // vertex 2, x, β₀
    let mut pose_dirs = vec![0.0; 4 * 3 * 9];
    pose_dirs[2 * 27 + 2 * 9] = 1.0; // vertex 2, z, feature 0
    BodyModel {
        template,
        shape_dirs,
        n_betas: 1,
        pose_dirs,
        // Root: ¼ v0 + ¼ v1 + ½ v3 = origin; child: ½ v0 + ½ v1 = (0, 1, 0).
        joint_regressor: vec![
            vec![(0, 0.25), (1, 0.25), (3, 0.5)],
            vec![(0, 0.5), (1, 0.5)],
        ],
        weights: vec![
            vec![(0, 1.0)],
            vec![(0, 1.0)],
            vec![(1, 1.0)],
            vec![(0, 1.0)],
        ],
        parents: vec![None, Some(0)],
        faces: vec![[0, 1, 2]],
    }
}

#[test]
fn lbs_matches_a_hand_computed_two_joint_body() {
    let m = tiny();
    m.validate().unwrap();
    let r1 = DVec3::new(0.0, 0.0, 0.7);
    let pose = BodyPose {
        betas: vec![0.2],
        body_pose: vec![r1],
        global_orient: DVec3::ZERO,
        transl: DVec3::new(1.0, 0.0, 0.0),
    };
    let out = m.pose(&pose).unwrap();
    let rot = axis_angle_to_matrix(r1);
    let feature0 = (rot - DMat3::IDENTITY).row(0).x;
    // Vertex 2: shaped (+0.2 x), pose-corrected (+feature0 z), then rotated about the child
    // joint (0, 1, 0) and translated.
    let rest = DVec3::new(0.2, 2.0, feature0);
    let expected = rot * (rest - DVec3::Y) + DVec3::Y + pose.transl;
    assert!(
        (out.vertices[2] - expected).length() < 1e-12,
        "{} vs {expected}",
        out.vertices[2]
    );
    // Root-bound vertices only move with the translation.
    assert!((out.vertices[3] - DVec3::new(1.0, -1.0, 0.0)).length() < 1e-12);
    assert!((out.joints[1] - DVec3::new(1.0, 1.0, 0.0)).length() < 1e-12);
}

#[test]
fn the_open_body_round_trips_through_npz_and_its_limbs_move_independently() {
    let m = open_body();
    let p = tmp("open_body.npz");
    m.save_npz(&p).unwrap();
    let back = BodyModel::load_npz(&p).unwrap();
    assert_eq!(back.n_vertices(), m.n_vertices());
    assert_eq!(back.parents, m.parents);
    assert_eq!(back.faces, m.faces);
    let rest = back.pose(&BodyPose::rest(24)).unwrap();
    for (a, b) in rest.vertices.iter().zip(&m.template) {
        assert!((*a - *b).length() < 1e-12);
    }
    // Bending the left elbow (joint 18, body_pose index 17) moves the left wrist but not
    // the right one, and keeps the left shoulder.
    let mut pose = BodyPose::rest(24);
    pose.body_pose[17] = DVec3::new(0.0, 1.2, 0.0);
    let bent = back.pose(&pose).unwrap();
    assert!((bent.joints[20] - rest.joints[20]).length() > 0.1);
    assert!((bent.joints[21] - rest.joints[21]).length() < 1e-12);
    assert!((bent.joints[16] - rest.joints[16]).length() < 1e-12);
    // The forearm keeps its length.
    let len = |p: &smpl::Posed| (p.joints[20] - p.joints[18]).length();
    assert!((len(&bent) - len(&rest)).abs() < 1e-12);
}

#[test]
fn broken_model_files_name_the_file_and_the_array() {
    let p = tmp("broken.npz");
    let mut arrays = BTreeMap::new();
    arrays.insert(
        "v_template".to_string(),
        Array::new(vec![2, 3], vec![0.0; 6]).unwrap(),
    );
    write_npz(&p, &arrays, &[]).unwrap();
    let e = BodyModel::load_npz(&p).unwrap_err().to_string();
    assert!(
        e.contains("broken.npz") && e.contains("kintree_table"),
        "{e}"
    );
    std::fs::write(&p, b"not a zip").unwrap();
    let e = BodyModel::load_npz(&p).unwrap_err().to_string();
    assert!(e.contains("broken.npz") && e.contains("zip"), "{e}");
    let e = BodyModel::load_npz(&tmp("absent.npz"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.npz"), "{e}");
    // A pose of the wrong length is refused.
    let e = open_body()
        .pose(&BodyPose::rest(10))
        .unwrap_err()
        .to_string();
    assert!(e.contains("body-pose"), "{e}");
}
