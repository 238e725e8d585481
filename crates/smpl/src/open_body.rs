//! `OpenBody`: a procedurally generated, licence-free articulated body with SMPL's 24-joint
//! tree and joint names, so every downstream module runs identically without the licensed
//! SMPL files. **It is not SMPL**: its surface is one closed capsule per bone (about 5.6k
//! vertices in all), its skinning weights fall off smoothly with the distance to each bone,
//! it has two shape coefficients (β₀ height, β₁ girth) and no pose blend shapes.

use glam::DVec3;

use crate::{BodyModel, SMPL_PARENTS};

/// Rest-pose (T-pose) joint positions in metres for a ~1.7 m body; x to the body's left, y up,
/// z forward, the pelvis at the origin.
const REST_JOINTS: [[f64; 3]; 24] = [
    [0.0, 0.0, 0.0],
    [0.07, -0.09, 0.0],
    [-0.07, -0.09, 0.0],
    [0.0, 0.11, -0.01],
    [0.10, -0.47, 0.01],
    [-0.10, -0.47, 0.01],
    [0.0, 0.24, -0.01],
    [0.09, -0.87, -0.02],
    [-0.09, -0.87, -0.02],
    [0.0, 0.30, 0.0],
    [0.11, -0.93, 0.10],
    [-0.11, -0.93, 0.10],
    [0.0, 0.51, -0.01],
    [0.08, 0.42, -0.01],
    [-0.08, 0.42, -0.01],
    [0.0, 0.62, 0.03],
    [0.18, 0.45, -0.02],
    [-0.18, 0.45, -0.02],
    [0.44, 0.45, -0.03],
    [-0.44, 0.45, -0.03],
    [0.69, 0.45, -0.02],
    [-0.69, 0.45, -0.02],
    [0.78, 0.45, -0.02],
    [-0.78, 0.45, -0.02],
];

/// Radius (m) of the capsule of the bone ending at each joint (index = child joint).
const RADII: [f64; 24] = [
    0.0, 0.09, 0.09, 0.12, 0.075, 0.075, 0.13, 0.05, 0.05, 0.13, 0.04, 0.04, 0.05, 0.06, 0.06,
    0.095, 0.055, 0.055, 0.045, 0.045, 0.035, 0.035, 0.03, 0.03,
];

/// Around-the-axis vertices of a ring.
const SEGMENTS: usize = 16;
/// Rings along the cylinder part, and per hemispherical cap.
const RINGS: usize = 8;
const CAP_RINGS: usize = 3;

/// One bone's capsule: vertices, faces (local indices) and the rings at either joint.
struct Capsule {
    vertices: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    start_ring: std::ops::Range<usize>,
    end_ring: std::ops::Range<usize>,
}

/// Two unit vectors completing `d` to a right-handed basis.
fn basis(d: DVec3) -> (DVec3, DVec3) {
    let helper = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let e1 = d.cross(helper).normalize();
    (e1, d.cross(e1))
}

fn capsule(a: DVec3, b: DVec3, r: f64) -> Capsule {
    let d = (b - a).normalize();
    let len = (b - a).length();
    let (e1, e2) = basis(d);
    let ring = |centre: DVec3, radius: f64| -> Vec<DVec3> {
        (0..SEGMENTS)
            .map(|s| {
                let t = s as f64 / SEGMENTS as f64 * std::f64::consts::TAU;
                centre + radius * (t.cos() * e1 + t.sin() * e2)
            })
            .collect()
    };
    // Rings from the pole behind `a` to the pole beyond `b`.
    let mut rings: Vec<Vec<DVec3>> = Vec::new();
    for k in (1..=CAP_RINGS).rev() {
        let phi = k as f64 / (CAP_RINGS + 1) as f64 * std::f64::consts::FRAC_PI_2;
        rings.push(ring(a - d * r * phi.sin(), r * phi.cos()));
    }
    let start = rings.len();
    for k in 0..=RINGS {
        rings.push(ring(a + d * len * k as f64 / RINGS as f64, r));
    }
    let end = rings.len() - 1;
    for k in 1..=CAP_RINGS {
        let phi = k as f64 / (CAP_RINGS + 1) as f64 * std::f64::consts::FRAC_PI_2;
        rings.push(ring(b + d * r * phi.sin(), r * phi.cos()));
    }
    let mut vertices = vec![a - d * r];
    for ring in &rings {
        vertices.extend(ring);
    }
    vertices.push(b + d * r);
    let idx = |ring: usize, s: usize| (1 + ring * SEGMENTS + s % SEGMENTS) as u32;
    let last = (vertices.len() - 1) as u32;
    let mut faces = Vec::new();
    // Orientation: with e1 × e2 = d, increasing s turns counter-clockwise seen from +d, so
    // these windings face outwards.
    for s in 0..SEGMENTS {
        faces.push([0, idx(0, s + 1), idx(0, s)]);
    }
    for k in 0..rings.len() - 1 {
        for s in 0..SEGMENTS {
            faces.push([idx(k, s), idx(k, s + 1), idx(k + 1, s + 1)]);
            faces.push([idx(k, s), idx(k + 1, s + 1), idx(k + 1, s)]);
        }
    }
    let top = rings.len() - 1;
    for s in 0..SEGMENTS {
        faces.push([idx(top, s), idx(top, s + 1), last]);
    }
    let ring_range = |k: usize| 1 + k * SEGMENTS..1 + (k + 1) * SEGMENTS;
    Capsule {
        vertices,
        faces,
        start_ring: ring_range(start),
        end_ring: ring_range(end),
    }
}

/// Distance from `p` to the segment [a, b].
fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    (a + t * ab - p).length()
}

/// The OpenBody model (see the module docs).
pub fn open_body() -> BodyModel {
    let joints: Vec<DVec3> = REST_JOINTS.iter().map(|j| DVec3::from_array(*j)).collect();
    let j = joints.len();
    // Bones: parent → child, one per non-root joint; the bone moves with the parent joint.
    let bones: Vec<(usize, usize)> = (1..j)
        .filter_map(|c| SMPL_PARENTS[c].map(|p| (p, c)))
        .collect();
    let (mut template, mut faces) = (Vec::new(), Vec::new());
    let mut owner = Vec::new();
    let mut joint_rings: Vec<Option<Vec<u32>>> = vec![None; j];
    for (bi, &(p, c)) in bones.iter().enumerate() {
        let cap = capsule(joints[p], joints[c], RADII[c]);
        let base = template.len() as u32;
        faces.extend(cap.faces.iter().map(|f| f.map(|i| i + base)));
        let ring = |r: std::ops::Range<usize>| r.map(|i| i as u32 + base).collect::<Vec<_>>();
        // A ring around the axis at a joint averages exactly to the joint: the regressor.
        if joint_rings[p].is_none() {
            joint_rings[p] = Some(ring(cap.start_ring.clone()));
        }
        joint_rings[c].get_or_insert_with(|| ring(cap.end_ring.clone()));
        owner.extend(std::iter::repeat_n(bi, cap.vertices.len()));
        template.extend(cap.vertices);
    }
    let v = template.len();
    // Skinning: w_b ∝ 1 / (ε + (d_b / r_b)⁴) over the bones, the four largest kept; a bone
    // drives its vertices with its parent joint's transform.
    let weights: Vec<Vec<(u32, f64)>> = template
        .iter()
        .map(|x| {
            let mut per_joint = vec![0.0f64; j];
            for &(p, c) in &bones {
                let d = segment_distance(*x, joints[p], joints[c]) / RADII[c];
                per_joint[p] += 1.0 / (1e-3 + d.powi(4));
            }
            let mut w: Vec<(u32, f64)> = per_joint
                .iter()
                .enumerate()
                .filter(|(_, w)| **w > 0.0)
                .map(|(k, w)| (k as u32, *w))
                .collect();
            w.sort_by(|a, b| b.1.total_cmp(&a.1));
            w.truncate(4);
            let s: f64 = w.iter().map(|x| x.1).sum();
            w.iter().map(|(k, x)| (*k, x / s)).collect()
        })
        .collect();
    let joint_regressor = joint_rings
        .into_iter()
        .map(|r| {
            let r = r.unwrap_or_default();
            let w = 1.0 / r.len().max(1) as f64;
            r.into_iter().map(|i| (i, w)).collect()
        })
        .collect();
    // β₀: +10 % height per unit (every point scales in y about the pelvis); β₁: +15 % girth
    // per unit (points move away from their bone's axis). Both are linear in β, as SMPL's.
    let mut shape_dirs = vec![0.0; v * 3 * 2];
    for (i, x) in template.iter().enumerate() {
        let height = DVec3::new(0.0, 0.1 * x.y, 0.0);
        let (p, c) = bones[owner[i]];
        let (a, b) = (joints[p], joints[c]);
        let ab = b - a;
        let t = ((*x - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        let girth = 0.15 * (*x - (a + t * ab));
        for k in 0..3 {
            shape_dirs[i * 6 + k * 2] = height[k];
            shape_dirs[i * 6 + k * 2 + 1] = girth[k];
        }
    }
    BodyModel {
        template,
        shape_dirs,
        n_betas: 2,
        pose_dirs: Vec::new(),
        joint_regressor,
        weights,
        parents: SMPL_PARENTS.to_vec(),
        faces,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_open_body_is_valid_closed_and_regresses_its_joints() {
        let m = open_body();
        m.validate().unwrap();
        assert!(
            (5000..7000).contains(&m.n_vertices()),
            "{} vertices",
            m.n_vertices()
        );
        // Closed: every edge is shared by exactly two faces, in opposite directions.
        let mut edges = std::collections::HashMap::new();
        for f in &m.faces {
            for k in 0..3 {
                *edges.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times one way");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} has no twin");
        }
        let joints = m.regress_joints(&m.template);
        for (k, jk) in joints.iter().enumerate() {
            assert!(
                (*jk - DVec3::from_array(REST_JOINTS[k])).length() < 1e-9,
                "joint {k}"
            );
        }
    }
}
