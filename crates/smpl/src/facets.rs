//! Gaussians on mesh facets (§IV-A1): one per face (or per sub-face sample), centred on the
//! facet, sized by its area, flattened along its normal, and bound by barycentric coordinates
//! so they follow the skinned mesh.

use glam::{DMat3, DQuat, DVec3, Quat, Vec3};
use splat_core::{GaussianCloud, GaussianInit};

/// Where a Gaussian sits on the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FacetBinding {
    /// The face.
    pub face: u32,
    /// Barycentric coordinates on it (sum 1).
    pub barycentric: [f64; 3],
}

/// Placement options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FacetOptions {
    /// Samples per face along each edge: 1 → one Gaussian at the centroid; n → n(n+1)/2
    /// Gaussians on a regular barycentric grid.
    pub per_edge: usize,
    /// Thickness along the normal as a fraction of the in-plane scale.
    pub flatness: f64,
    /// Opacity of new Gaussians (the paper randomises opacity and colour; a fixed start
    /// keeps runs deterministic, colours come from `seed`).
    pub opacity: f32,
    /// Seed of the random colours.
    pub seed: u64,
}

impl Default for FacetOptions {
    fn default() -> Self {
        Self {
            per_edge: 1,
            flatness: 0.1,
            opacity: 0.8,
            seed: 1,
        }
    }
}

/// A face's frame: centre, in-plane axis, normal, area.
fn face_frame(vertices: &[DVec3], f: [u32; 3]) -> (DVec3, DVec3, DVec3, f64) {
    let [a, b, c] = f.map(|i| vertices[i as usize]);
    let cross = (b - a).cross(c - a);
    let area = 0.5 * cross.length();
    let normal = cross.normalize_or_zero();
    ((a + b + c) / 3.0, (b - a).normalize_or_zero(), normal, area)
}

/// The rotation taking the Gaussian's local (x, y, z) to (edge, normal × edge, normal).
fn facet_rotation(edge: DVec3, normal: DVec3) -> Quat {
    let y = normal.cross(edge);
    DQuat::from_mat3(&DMat3::from_cols(edge, y, normal))
        .normalize()
        .as_quat()
}

/// Gaussians on every face of the mesh and their bindings (same order).
pub fn gaussians_on_facets(
    vertices: &[DVec3],
    faces: &[[u32; 3]],
    opts: &FacetOptions,
) -> (GaussianCloud, Vec<FacetBinding>) {
    let n = opts.per_edge.max(1);
    let samples: Vec<[f64; 3]> = if n == 1 {
        vec![[1.0 / 3.0; 3]]
    } else {
        let mut s = Vec::new();
        for i in 0..n {
            for j in 0..n - i {
                // Cell centres of the n × n barycentric subdivision's upright triangles.
                let (u, v) = (
                    (i as f64 + 1.0 / 3.0) / n as f64,
                    (j as f64 + 1.0 / 3.0) / n as f64,
                );
                s.push([1.0 - u - v, u, v]);
            }
        }
        s
    };
    let mut rng = fastrand::Rng::with_seed(opts.seed);
    let mut cloud = GaussianCloud::new();
    let mut bindings = Vec::new();
    for (fi, f) in faces.iter().enumerate() {
        let (_, edge, normal, area) = face_frame(vertices, *f);
        if area <= 0.0 {
            continue; // A degenerate face has no normal to orient a splat.
        }
        // Each sample covers area / count; a disc of that area has radius √(A/π).
        let sigma = (area / samples.len() as f64 / std::f64::consts::PI).sqrt();
        let rotation = facet_rotation(edge, normal);
        for bary in &samples {
            let [a, b, c] = f.map(|i| vertices[i as usize]);
            let mean = bary[0] * a + bary[1] * b + bary[2] * c;
            cloud.push(GaussianInit {
                mean: mean.as_vec3(),
                scale: Vec3::new(sigma as f32, sigma as f32, (sigma * opts.flatness) as f32),
                rotation,
                opacity: opts.opacity,
                color: Vec3::new(rng.f32(), rng.f32(), rng.f32()),
            });
            bindings.push(FacetBinding {
                face: fi as u32,
                barycentric: *bary,
            });
        }
    }
    (cloud, bindings)
}

/// Moves bound Gaussians onto a deformed copy of the mesh: centres by their barycentric
/// coordinates, rotations by the change of their face's frame (scales, colours, opacities
/// are kept, as the paper shares them between frames).
pub fn follow_mesh(
    cloud: &mut GaussianCloud,
    bindings: &[FacetBinding],
    faces: &[[u32; 3]],
    rest: &[DVec3],
    deformed: &[DVec3],
) {
    for (k, b) in bindings.iter().enumerate() {
        let f = faces[b.face as usize];
        let [a, bb, c] = f.map(|i| deformed[i as usize]);
        let w = b.barycentric;
        cloud.means[k] = (w[0] * a + w[1] * bb + w[2] * c).as_vec3();
        let (_, e0, n0, _) = face_frame(rest, f);
        let (_, e1, n1, _) = face_frame(deformed, f);
        let r0 = facet_rotation(e0, n0);
        let r1 = facet_rotation(e1, n1);
        cloud.rotations[k] = (r1 * r0.conjugate() * cloud.rotations[k]).normalize();
    }
}
