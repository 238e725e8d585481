//! Optimisation between neighbouring local maps (§V-B, eq. 12): ICP on Gaussian centres
//! alternating with the appearance loss of map n+1 rendered from map n's keyframe cameras,
//! refining the correction ΔT_{n,n+1} that is then applied to map n+1 (and everything after).

use std::collections::HashMap;

use faer::Mat;
use glam::{DVec3, Vec3};
use splat_core::loss::{AppearanceWeights, appearance};
use splat_core::optim::{AdamConfig, AdamState};
use splat_core::{Camera, GaussianCloud, Pose, Rasterizer, RenderOptions, Twist};

use crate::LocalMap;

/// Options of the local-map alignment (TOML section `[mapping.align]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapAlignConfig {
    /// Whether a finished local map is corrected against the one before it (§V-B, eq. 12);
    /// off is the paper's "without correction" ablation (Table V). Loop closure uses the
    /// same alignment and is switched separately (`[mapping.loop_closure]`).
    pub enabled: bool,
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
        // ICP stays on: appearance steps of Adam move ΔT by at most ~lr per iteration, so
        // without ICP a loop correction of decimetres is out of reach (docs/tuning.md).
        Self {
            enabled: true,
            alternations: 2,
            icp_iterations: 10,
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

/// Neighbours that define a reference point's plane: a splat and the 3×3 around it, plus one.
const NORMAL_NEIGHBOURS: usize = 10;

/// Centres of `cloud` hashed into cubes of edge `cell`, for neighbourhood queries.
pub(crate) struct Grid<'a> {
    points: &'a [Vec3],
    cell: f32,
    cells: HashMap<(i32, i32, i32), Vec<u32>>,
}

impl<'a> Grid<'a> {
    pub(crate) fn new(points: &'a [Vec3], cell: f32) -> Self {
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

    /// Indices of the points in the 3×3×3 cells around `p`.
    fn around(&self, p: Vec3) -> impl Iterator<Item = u32> + '_ {
        let (x, y, z) = Self::key(p, self.cell);
        (-1..=1)
            .flat_map(move |dx| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dz| (dx, dy, dz))))
            .filter_map(move |(dx, dy, dz)| self.cells.get(&(x + dx, y + dy, z + dz)))
            .flatten()
            .copied()
    }

    /// The index of the nearest point within `cell` of `p`.
    pub(crate) fn nearest(&self, p: Vec3) -> Option<u32> {
        self.around(p)
            .map(|i| (self.points[i as usize].distance_squared(p), i))
            .filter(|(d, _)| *d <= self.cell * self.cell)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, i)| i)
    }

    /// Distance of `p` to the reference surface: along the normal at its nearest point,
    /// `None` where it has no near point or that point no normal.
    pub(crate) fn plane_distance(&self, p: Vec3) -> Option<f32> {
        let j = self.nearest(p)?;
        let n = self.normal(j)?;
        Some(n.dot((p - self.points[j as usize]).as_dvec3()).abs() as f32)
    }

    /// The surface normal at point `i`: the least-variance direction of its
    /// [`NORMAL_NEIGHBOURS`] nearest neighbours, or `None` where they are too few or not
    /// planar (an edge, a corner, a lone splat).
    fn normal(&self, i: u32) -> Option<DVec3> {
        let p = self.points[i as usize];
        let mut near: Vec<(f32, DVec3)> = self
            .around(p)
            .map(|j| {
                let q = self.points[j as usize];
                (q.distance_squared(p), q.as_dvec3())
            })
            .collect();
        if near.len() < NORMAL_NEIGHBOURS {
            return None;
        }
        near.select_nth_unstable_by(NORMAL_NEIGHBOURS - 1, |a, b| a.0.total_cmp(&b.0));
        let near: Vec<DVec3> = near[..NORMAL_NEIGHBOURS].iter().map(|n| n.1).collect();
        plane_normal(&near)
    }
}

/// The least-variance direction of `points` (unit, either sign), or `None` where they are
/// not planar: the smallest eigenvalue of their covariance is not well below the middle one
/// (an edge, a corner, a line).
pub fn plane_normal(points: &[DVec3]) -> Option<DVec3> {
    let mean = points.iter().sum::<DVec3>() / points.len() as f64;
    let mut cov = Mat::<f64>::zeros(3, 3);
    for q in points {
        let d = *q - mean;
        for r in 0..3 {
            for c in 0..3 {
                cov[(r, c)] += d[r] * d[c];
            }
        }
    }
    let eig = cov.self_adjoint_eigen(faer::Side::Lower).ok()?;
    let s = eig.S().column_vector();
    // Eigenvalues ascend: planar when the smallest is well below the middle one.
    if !(s[0] < 0.25 * s[1]) {
        return None;
    }
    let u = eig.U();
    Some(DVec3::new(u[(0, 0)], u[(1, 0)], u[(2, 0)]))
}

/// Point-to-plane ICP (Gauss–Newton on the left twist of ΔT) of the moving centres onto the
/// reference surface, whose normals come from the reference centres' neighbourhoods.
fn icp(reference: &Grid<'_>, moving: &[Vec3], mut delta: Pose, cfg: &MapAlignConfig) -> Pose {
    let stride = (moving.len() / cfg.samples.max(1)).max(1);
    let mut normals: HashMap<u32, Option<DVec3>> = HashMap::new();
    // Huber scale of the plane distance: a third of the correspondence radius.
    let k = f64::from(cfg.max_distance_m) / 3.0;
    for _ in 0..cfg.icp_iterations {
        let mut h = Mat::<f64>::zeros(6, 6);
        let mut g = Mat::<f64>::zeros(6, 1);
        let mut n_pairs = 0usize;
        for p in moving.iter().step_by(stride) {
            let q = delta.transform_point(p.as_dvec3());
            let Some(j) = reference.nearest(q.as_vec3()) else {
                continue;
            };
            let Some(n) = *normals.entry(j).or_insert_with(|| reference.normal(j)) else {
                continue;
            };
            let r = n.dot(q - reference.points[j as usize].as_dvec3());
            // ∂(n·q)/∂[ρ, φ] for q ← exp([ρ, φ])·q: [n, q × n].
            let jac = {
                let c = q.cross(n);
                [n.x, n.y, n.z, c.x, c.y, c.z]
            };
            let w = if r.abs() <= k { 1.0 } else { k / r.abs() };
            for a in 0..6 {
                g[(a, 0)] += w * jac[a] * r;
                for b in 0..6 {
                    h[(a, b)] += w * jac[a] * jac[b];
                }
            }
            n_pairs += 1;
        }
        if n_pairs < 6 {
            break;
        }
        let Some(step) = constrained_step(&h, &g) else {
            break;
        };
        let xi = Twist::from_array(step);
        delta = Pose::exp(xi) * delta;
        if xi.rho.length() < 1e-5 && xi.phi.length() < 1e-5 {
            break;
        }
    }
    delta
}

/// Eigenvalues of the ICP normal matrix below this fraction of the largest mark directions
/// that the planes do not constrain.
const DEGENERATE_EIGEN_RATIO: f64 = 1e-2;

/// The eigen-directions of a 6×6 Gauss–Newton normal matrix, split by how well the
/// residuals constrain them.
#[derive(Clone, Debug, PartialEq)]
pub struct Directions {
    /// Eigenvalue and unit eigenvector of each constrained direction.
    pub constrained: Vec<(f64, [f64; 6])>,
    /// Unit eigenvectors of the directions whose eigenvalue is below `min_ratio` of the
    /// largest: the residuals do not tell where the solution lies along them.
    pub free: Vec<[f64; 6]>,
}

impl Directions {
    /// Splits `h`'s eigen-directions; `None` when `h` is zero or not finite.
    pub fn of(h: &Mat<f64>, min_ratio: f64) -> Option<Self> {
        let eig = h.self_adjoint_eigen(faer::Side::Lower).ok()?;
        let (s, u) = (eig.S().column_vector(), eig.U());
        let largest = s[5];
        if !(largest > 0.0) {
            return None;
        }
        let mut out = Self {
            constrained: Vec::new(),
            free: Vec::new(),
        };
        for k in 0..6 {
            let v = std::array::from_fn(|a| u[(a, k)]);
            if s[k] < min_ratio * largest {
                out.free.push(v);
            } else {
                out.constrained.push((s[k], v));
            }
        }
        Some(out)
    }

    /// The Gauss–Newton step −H⁻¹g within the constrained directions (zero along the free
    /// ones).
    pub fn step(&self, g: &Mat<f64>) -> [f64; 6] {
        let mut step = [0.0; 6];
        for (s, u) in &self.constrained {
            let proj = (0..6).map(|a| u[a] * g[(a, 0)]).sum::<f64>() / s;
            for (st, ua) in step.iter_mut().zip(u) {
                *st -= proj * ua;
            }
        }
        step
    }
}

/// The Gauss–Newton step −H⁻¹g restricted to the directions the planes constrain: a wall
/// seen alone leaves sliding along it free, and there the step would follow noise
/// (degeneracy-aware ICP, Zhang et al. ICRA 2016); those directions are left to the
/// appearance term.
fn constrained_step(h: &Mat<f64>, g: &Mat<f64>) -> Option<[f64; 6]> {
    Some(Directions::of(h, DEGENERATE_EIGEN_RATIO)?.step(g))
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
    raster: &mut dyn Rasterizer,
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
        let out = raster.render(moving, &cam, &RenderOptions::default())?;
        let loss = appearance(
            &out.color,
            &out.depth,
            &kf.frame.rgb,
            &kf.frame.depth,
            AppearanceWeights::default(),
            kf.static_mask.as_ref(),
        )?;
        let g = raster.backward(&out, moving, &loss.grads())?;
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
    raster: &mut dyn Rasterizer,
    reference: &LocalMap,
    moving: &LocalMap,
    cfg: &MapAlignConfig,
) -> splat_core::Result<Pose> {
    let grid = Grid::new(&reference.cloud.means, cfg.max_distance_m);
    let mut delta = Pose::IDENTITY;
    for _ in 0..cfg.alternations {
        delta = icp(&grid, &moving.cloud.means, delta, cfg);
        delta = refine_appearance(raster, reference, &moving.cloud, delta, cfg)?;
    }
    Ok(delta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_to_plane_icp_recovers_a_known_motion_of_three_planes() {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let (a, b) = (i as f32 * 0.05, j as f32 * 0.05);
                pts.push(Vec3::new(a, b, 2.0));
                pts.push(Vec3::new(0.0, a, b));
                pts.push(Vec3::new(a, 0.0, b));
            }
        }
        let grid = Grid::new(&pts, 0.15);
        let err = Pose::exp(Twist::from_array([0.03, -0.02, 0.02, 0.01, 0.015, -0.01]));
        let moving: Vec<Vec3> = pts
            .iter()
            .map(|p| err.transform_point(p.as_dvec3()).as_vec3())
            .collect();
        let cfg = MapAlignConfig {
            icp_iterations: 10,
            ..MapAlignConfig::default()
        };
        let residual = icp(&grid, &moving, Pose::IDENTITY, &cfg) * err;
        assert!(residual.translation.length() < 1e-5, "{residual:?}");
        assert!(residual.angle_rad() < 1e-5, "{residual:?}");
    }

    #[test]
    fn normals_exist_on_planes_only() {
        let plane: Vec<Vec3> = (0..400)
            .map(|i| Vec3::new((i % 20) as f32 * 0.05, (i / 20) as f32 * 0.05, 1.0))
            .collect();
        let grid = Grid::new(&plane, 0.15);
        let n = grid.normal(210).unwrap();
        assert!(n.z.abs() > 0.999, "{n:?}");
        let line: Vec<Vec3> = (0..40)
            .map(|i| Vec3::new(i as f32 * 0.05, 0.0, 1.0))
            .collect();
        assert!(Grid::new(&line, 0.15).normal(20).is_none());
    }
}
