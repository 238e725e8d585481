//! OBJ files and Gaussians bound to facets.

#![allow(clippy::unwrap_used)]

use glam::{DVec3, Vec3};
use smpl::obj::{read_obj, write_obj};
use smpl::{BodyPose, FacetOptions, follow_mesh, gaussians_on_facets, open_body};

fn normal(v: &[DVec3], f: [u32; 3]) -> DVec3 {
    let [a, b, c] = f.map(|i| v[i as usize]);
    (b - a).cross(c - a).normalize()
}

#[test]
fn obj_round_trips_through_tobj() {
    let m = open_body();
    let p = std::env::temp_dir().join(format!("pgslam-smpl-{}.obj", std::process::id()));
    write_obj(&p, &m.template, &m.faces).unwrap();
    let (v, f) = read_obj(&p).unwrap();
    // tobj may renumber vertices; the triangles must be the same points in the same order.
    assert_eq!(f.len(), m.faces.len());
    let same = f.iter().zip(&m.faces).all(|(a, b)| {
        (0..3).all(|i| (v[a[i] as usize] - m.template[b[i] as usize]).length() < 1e-5)
    });
    assert!(same, "triangles differ after the OBJ round trip");
    let e = read_obj(std::path::Path::new("/nonexistent/x.obj"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.obj"), "{e}");
}

#[test]
fn facet_gaussians_lie_on_their_faces_and_follow_the_skinned_mesh() {
    let m = open_body();
    let (mut cloud, bindings) =
        gaussians_on_facets(&m.template, &m.faces, &FacetOptions::default());
    assert_eq!(cloud.len(), m.faces.len());
    cloud.validate().unwrap();
    for (k, b) in bindings.iter().enumerate().step_by(97) {
        let f = m.faces[b.face as usize];
        let centroid = f.iter().map(|i| m.template[*i as usize]).sum::<DVec3>() / 3.0;
        assert!((cloud.means[k].as_dvec3() - centroid).length() < 1e-6);
        // The thin axis (local z) is the face normal.
        let z = (cloud.rotations[k] * Vec3::Z).as_dvec3();
        assert!(z.dot(normal(&m.template, f)) > 0.9999, "{k}");
    }
    let finer = gaussians_on_facets(
        &m.template,
        &m.faces,
        &FacetOptions {
            per_edge: 3,
            ..FacetOptions::default()
        },
    );
    assert_eq!(finer.0.len(), 6 * m.faces.len());

    let mut pose = BodyPose::rest(24);
    pose.body_pose[17] = DVec3::new(0.0, 1.2, 0.0);
    pose.global_orient = DVec3::new(0.0, 0.5, 0.0);
    let posed = m.pose(&pose).unwrap();
    follow_mesh(
        &mut cloud,
        &bindings,
        &m.faces,
        &m.template,
        &posed.vertices,
    );
    for (k, b) in bindings.iter().enumerate().step_by(97) {
        let f = m.faces[b.face as usize];
        let centroid = f.iter().map(|i| posed.vertices[*i as usize]).sum::<DVec3>() / 3.0;
        assert!((cloud.means[k].as_dvec3() - centroid).length() < 1e-6);
        let z = (cloud.rotations[k] * Vec3::Z).as_dvec3();
        assert!(z.dot(normal(&posed.vertices, f)) > 0.9999, "{k}");
    }
}
