//! Optimisation between neighbouring local maps (§V-B, eq. 12): ICP on Gaussian centres
//! alternating with the appearance loss of map n+1 rendered from map n's keyframe cameras,
//! refining the correction ΔT_{n,n+1} that is then applied to map n+1 (and everything after).

use std::collections::HashMap;

use faer::Mat;
use glam::{DMat3, DQuat, DVec3, Vec3};
use splat_core::loss::{AppearanceWeights, appearance};
use splat_core::optim::{AdamConfig, AdamState};
use splat_core::{Camera, GaussianCloud, Pose, RenderOptions, Twist, render};

use crate::LocalMap;

/// Options of the local-map alignment (TOML section `[mapping.align]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapAlignConfig {
    /// ICP ↔ appearance alternations.
    pub alternations: usize,
    /// ICP iterations per alternation.
    pub icp_iterations: usize,
    /// ICP correspondences farther apart than this are ignored (m).
    pub max_distance_m: f32,
    /// Centres of the moving map used by ICP (evenly strided).
    pub samples: usize,
    /// Appearance iterations per alternation (each renders one reference keyframe).
    pub appearance_iterations: usize,
    /// Adam step sizes of ΔT (m, rad).
    pub lr_translation: f32,
    /// See `lr_translation`.
    pub lr_rotation: f32,
}

impl Default for MapAlignConfig {
    fn default() -> Self {
        // Measured on the corner scene of `tests/align_maps.rs` (7.4 cm mean misplacement):
        // appearance alone, 2×60 iterations → 1.3 cm; adding point-to-point ICP on the sparse,
        // differently sampled centres of two maps made it worse (2.5–5.2 cm), so ICP is off
        // by default until a point-to-plane variant exists.
        Self {
            alternations: 2,
            icp_iterations: 0,
            max_distance_m: 0.15,
            samples: 4000,
            appearance_iterations: 60,
            lr_translation: 2e-4,
            lr_rotation: 2e-4,
        }
    }
}

/// Moves a cloud by a rigid transform (centres and orientations).
pub fn transform_cloud(cloud: &mut GaussianCloud, t: &Pose) {
    let q = t.rotation.as_quat();
    for (m, r) in cloud.means.iter_mut().zip(&mut cloud.rotations) {
        *m = t.transform_point(m.as_dvec3()).as_vec3();
        *r = q * *r;
    }
}

/// Centres of `cloud` hashed into cubes of edge `cell`, for nearest-neighbour queries.
struct Grid<'a> {
    points: &'a [Vec3],
    cell: f32,
    cells: HashMap<(i32, i32, i32), Vec<u32>>,
}

impl<'a> Grid<'a> {
    fn new(points: &'a [Vec3], cell: f32) -> Self {
        let mut cells: HashMap<(i32, i32, i32), Vec<u32>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells.entry(Self::key(*p, cell)).or_default().push(i as u32);
        }
        Self {
            points,
            cell,
            cells,
        }
    }

    fn key(p: Vec3, cell: f32) -> (i32, i32, i32) {
        let k = (p / cell).floor();
        (k.x as i32, k.y as i32, k.z as i32)
    }

    /// The nearest point within `cell` of `p`.
    fn nearest(&self, p: Vec3) -> Option<Vec3> {
        let (x, y, z) = Self::key(p, self.cell);
        let mut best: Option<(f32, Vec3)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for &i in self
                        .cells
                        .get(&(x + dx, y + dy, z + dz))
                        .into_iter()
                        .flatten()
                    {
                        let q = self.points[i as usize];
                        let d = q.distance_squared(p);
                        if d <= self.cell * self.cell && best.is_none_or(|b| d < b.0) {
                            best = Some((d, q));
                        }
                    }
                }
            }
        }
        best.map(|b| b.1)
    }
}

/// The rigid transform minimising Σ‖dst − (R src + t)‖² (Kabsch), `None` if degenerate.
fn kabsch(src: &[DVec3], dst: &[DVec3]) -> Option<Pose> {
    let n = src.len();
    if n < 3 {
        return None;
    }
    let (ms, md) = (
        src.iter().sum::<DVec3>() / n as f64,
        dst.iter().sum::<DVec3>() / n as f64,
    );
    let mut cov = Mat::<f64>::zeros(3, 3);
    for (s, d) in src.iter().zip(dst) {
        let (a, b) = (*s - ms, *d - md);
        for i in 0..3 {
            for j in 0..3 {
                cov[(i, j)] += b[i] * a[j];
            }
        }
    }
    let svd = cov.svd().ok()?;
    let (u, v) = (svd.U(), svd.V());
    let g = |m: faer::MatRef<f64>| {
        DMat3::from_cols_array(&[
            m[(0, 0)],
            m[(1, 0)],
            m[(2, 0)],
            m[(0, 1)],
            m[(1, 1)],
            m[(2, 1)],
            m[(0, 2)],
            m[(1, 2)],
            m[(2, 2)],
        ])
    };
    let (u, v) = (g(u), g(v));
    let s = if u.determinant() * v.determinant() < 0.0 {
        DVec3::new(1.0, 1.0, -1.0)
    } else {
        DVec3::ONE
    };
    let r = u * DMat3::from_diagonal(s) * v.transpose();
    let rotation = DQuat::from_mat3(&r).normalize();
    Some(Pose {
        rotation,
        translation: md - r * ms,
    })
}

/// Point-to-point ICP of the moving centres (already moved by `delta`) onto the reference.
fn icp(reference: &Grid<'_>, moving: &[Vec3], mut delta: Pose, cfg: &MapAlignConfig) -> Pose {
    let stride = (moving.len() / cfg.samples.max(1)).max(1);
    for _ in 0..cfg.icp_iterations {
        let (mut src, mut dst) = (Vec::new(), Vec::new());
        for p in moving.iter().step_by(stride) {
            let q = delta.transform_point(p.as_dvec3());
            if let Some(n) = reference.nearest(q.as_vec3()) {
                src.push(q);
                dst.push(n.as_dvec3());
            }
        }
        let Some(step) = kabsch(&src, &dst) else {
            break;
        };
        delta = step * delta;
        if step.translation.length() < 1e-5 && step.angle_rad() < 1e-5 {
            break;
        }
    }
    delta
}

/// dL/dη for the left perturbation ΔT ← exp(η)·ΔT, given the renderer's gradient ∇ξ for the
/// left perturbation of the camera `c·ΔT`. Since c·exp(η)·ΔT = exp(Ad_c η)·c·ΔT,
/// ∇η = Ad_cᵀ ∇ξ with Ad_c = [[R, [t]×R], [0, R]] for `c` = camera_from_world = (R, t).
pub fn delta_gradient(c: &Pose, g: Twist) -> Twist {
    let rt = c.rotation.conjugate();
    Twist {
        rho: rt * g.rho,
        phi: rt * (g.phi - c.translation.cross(g.rho)),
    }
}

/// Appearance refinement of ΔT (eq. 12): map n+1, moved by ΔT, rendered from map n's keyframes.
fn refine_appearance(
    reference: &LocalMap,
    moving: &GaussianCloud,
    mut delta: Pose,
    cfg: &MapAlignConfig,
) -> splat_core::Result<Pose> {
    let (mut st_t, mut st_r) = (AdamState::default(), AdamState::default());
    let adam = AdamConfig {
        eps: 1e-8,
        ..AdamConfig::default()
    };
    let kfs = &reference.keyframes;
    for it in 0..cfg.appearance_iterations {
        let kf = &kfs[kfs.len() - 1 - it % kfs.len()];
        let c = kf.pose.inverse();
        let cam = Camera {
            intrinsics: kf.frame.intrinsics,
            camera_from_world: c * delta,
        };
        let out = render(moving, &cam, &RenderOptions::default())?;
        let loss = appearance(
            &out.color,
            &out.depth,
            &kf.frame.rgb,
            &kf.frame.depth,
            AppearanceWeights::default(),
        )?;
        let g = out.backward(moving, &loss.grads())?;
        let eta = delta_gradient(&c, g.pose).to_array().map(|v| v as f32);
        let (mut rho, mut phi) = ([0.0f32; 3], [0.0f32; 3]);
        st_t.step(&mut rho, &eta[..3], cfg.lr_translation, &adam);
        st_r.step(&mut phi, &eta[3..], cfg.lr_rotation, &adam);
        let step = [rho[0], rho[1], rho[2], phi[0], phi[1], phi[2]].map(f64::from);
        delta = Pose::exp(Twist::from_array(step)) * delta;
    }
    Ok(delta)
}

/// ΔT_{n,n+1} that best aligns `moving` (map n+1) to `reference` (map n).
///
/// # Errors
/// A render error.
pub fn align_neighbours(
    reference: &LocalMap,
    moving: &LocalMap,
    cfg: &MapAlignConfig,
) -> splat_core::Result<Pose> {
    let grid = Grid::new(&reference.cloud.means, cfg.max_distance_m);
    let mut delta = Pose::IDENTITY;
    for _ in 0..cfg.alternations {
        delta = icp(&grid, &moving.cloud.means, delta, cfg);
        delta = refine_appearance(reference, &moving.cloud, delta, cfg)?;
    }
    Ok(delta)
}
