//! Fitting the body to observations by Levenberg–Marquardt: the root rotation and
//! translation, the body pose Θ and optionally the shape β, from 3-D keypoints in metres
//! (e.g. BlazePose world landmarks; the landmark ↔ joint table is in `docs/smpl.md`) and/or the person's masked
//! depth point cloud, with a pose prior and temporal smoothness.

use faer::Mat;
use faer::linalg::solvers::Solve;
use glam::DVec3;
use rayon::prelude::*;

use crate::jacobian::PoseDerivatives;
use crate::nearest::{VertexGrid, nearest_by_scan};
use crate::{BodyModel, BodyPose, Error, Result};

/// Vertices per cell of the association's grid (the answer does not depend on it; the speed
/// does).
const VERTICES_PER_CELL: usize = 4;

/// A 3-D observation of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoint {
    /// Model joint index.
    pub joint: usize,
    /// Observed position (m), in the output frame.
    pub position: DVec3,
    /// Weight (1 / σ², σ in metres, relative to the others).
    pub weight: f64,
}

/// Fit options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// LM iterations at most.
    pub iterations: usize,
    /// Weight of ‖Θ_body‖² (keeps joints that the data does not constrain, such as the twist
    /// of a limb about its bone, at rest).
    pub pose_prior: f64,
    /// Weight of ‖Θ − Θ_previous‖² when a previous pose is given.
    pub temporal: f64,
    /// Estimate β too.
    pub fit_betas: bool,
    /// Weight of ‖β‖².
    pub shape_prior: f64,
    /// Weight of the point-cloud residuals relative to a unit-weight keypoint.
    pub point_weight: f64,
    /// Points of the cloud used (evenly strided).
    pub point_samples: usize,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            iterations: 30,
            pose_prior: 1e-4,
            temporal: 0.0,
            fit_betas: false,
            shape_prior: 1e-3,
            point_weight: 1.0,
            point_samples: 300,
        }
    }
}

/// The result of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The estimated parameters.
    pub pose: BodyPose,
    /// RMS distance of the keypoints to their joints (m), if any were given.
    pub keypoint_rmse_m: Option<f64>,
    /// RMS point-to-plane distance of the cloud points to their nearest vertices (m), if any
    /// were given.
    pub point_rmse_m: Option<f64>,
    /// LM iterations run.
    pub iterations: usize,
}

/// Parameter vector ↔ pose, in the order [`PoseDerivatives`] differentiates.
#[derive(Clone, Copy)]
struct Layout {
    joints: usize,
    betas: usize,
}

impl Layout {
    /// Index of the first β entry, one past the root's 6 and the joints' rotations.
    fn first_beta(&self) -> usize {
        6 + 3 * (self.joints - 1)
    }

    fn len(&self) -> usize {
        self.first_beta() + self.betas
    }

    fn pack(&self, p: &BodyPose) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.len());
        x.extend(p.global_orient.to_array());
        x.extend(p.transl.to_array());
        x.extend(p.body_pose.iter().flat_map(|v| v.to_array()));
        x.extend((0..self.betas).map(|k| p.betas.get(k).copied().unwrap_or(0.0)));
        x
    }

    fn unpack(&self, x: &[f64], fixed_betas: &[f64]) -> BodyPose {
        let v = |o: usize| DVec3::new(x[o], x[o + 1], x[o + 2]);
        BodyPose {
            global_orient: v(0),
            transl: v(3),
            body_pose: (0..self.joints - 1).map(|k| v(6 + 3 * k)).collect(),
            betas: if self.betas > 0 {
                x[self.first_beta()..].to_vec()
            } else {
                fixed_betas.to_vec()
            },
        }
    }
}

/// Area-weighted vertex normals of a triangle mesh.
fn vertex_normals(vertices: &[DVec3], faces: &[[u32; 3]]) -> Vec<DVec3> {
    let mut n = vec![DVec3::ZERO; vertices.len()];
    for f in faces {
        let [a, b, c] = f.map(|i| vertices[i as usize]);
        let face = (b - a).cross(c - a);
        for i in f {
            n[*i as usize] += face;
        }
    }
    n.into_iter().map(DVec3::normalize_or_zero).collect()
}

/// Fits `model` to keypoints and/or a point cloud from `init`.
///
/// # Errors
/// No observation, a keypoint naming a joint the model lacks, non-finite input, or an invalid
/// initial pose.
pub fn fit(
    model: &BodyModel,
    keypoints: &[Keypoint],
    points: &[DVec3],
    init: &BodyPose,
    previous: Option<&BodyPose>,
    cfg: &FitConfig,
) -> Result<Fit> {
    check_observations(model, keypoints, points)?;
    model.kinematics(init)?;
    let layout = Layout {
        joints: model.n_joints(),
        betas: if cfg.fit_betas { model.n_betas } else { 0 },
    };
    let stride = (points.len() / cfg.point_samples.max(1)).max(1);
    let problem = Problem {
        model,
        layout,
        keypoints,
        cloud: points.iter().step_by(stride).copied().collect(),
        init,
        prev: previous.map(|p| layout.pack(p)),
        cfg,
    };
    let mut x = layout.pack(init);
    let mut mu = 1e-3;
    let mut iterations = 0;
    for _ in 0..cfg.iterations {
        iterations += 1;
        if !problem.lm_step(&mut x, &mut mu)? {
            break;
        }
    }
    problem.report(&x, iterations)
}

/// Rejects fits without observations or with invalid ones.
fn check_observations(model: &BodyModel, keypoints: &[Keypoint], points: &[DVec3]) -> Result<()> {
    if keypoints.is_empty() && points.is_empty() {
        return Err(Error::Fit(
            "nothing to fit: no keypoints and no points".into(),
        ));
    }
    if let Some(k) = keypoints.iter().find(|k| k.joint >= model.n_joints()) {
        return Err(Error::Fit(format!(
            "keypoint for joint {} of {}",
            k.joint,
            model.n_joints()
        )));
    }
    if keypoints
        .iter()
        .any(|k| !k.position.is_finite() || !(k.weight >= 0.0))
        || points.iter().any(|p| !p.is_finite())
    {
        return Err(Error::Fit("non-finite keypoint, weight or point".into()));
    }
    Ok(())
}

/// One fitting problem: the model, what it is fitted to, and the priors.
struct Problem<'a> {
    model: &'a BodyModel,
    layout: Layout,
    keypoints: &'a [Keypoint],
    /// The subsampled point cloud.
    cloud: Vec<DVec3>,
    init: &'a BodyPose,
    /// The previous frame's packed parameters (temporal prior).
    prev: Option<Vec<f64>>,
    cfg: &'a FitConfig,
}

impl Problem<'_> {
    /// Nearest-vertex association of the cloud with that vertex's normal, refreshed every
    /// iteration (ICP style). The residual is point-to-plane: vertices are centimetres apart,
    /// so a point-to-point residual would pull the surface towards the vertices.
    fn associate(&self, x: &[f64]) -> Result<Vec<(u32, DVec3)>> {
        if self.cloud.is_empty() {
            return Ok(Vec::new());
        }
        let posed = self.model.pose(&self.layout.unpack(x, &self.init.betas))?;
        let normals = vertex_normals(&posed.vertices, &self.model.faces);
        let grid = VertexGrid::new(&posed.vertices, VERTICES_PER_CELL);
        Ok(self
            .cloud
            .par_iter()
            .map(|p| {
                let best = match &grid {
                    Some(g) => g.nearest(*p).0,
                    None => nearest_by_scan(&posed.vertices, *p),
                };
                (best as u32, normals[best])
            })
            .collect())
    }

    /// Keypoint, point-to-plane, pose-prior, temporal and shape-prior residuals at `x`.
    fn residuals(&self, x: &[f64], pairs: &[(u32, DVec3)]) -> Result<Vec<f64>> {
        let cfg = self.cfg;
        let pose = self.layout.unpack(x, &self.init.betas);
        let kin = self.model.kinematics(&pose)?;
        let joints = BodyModel::posed_joints(&kin);
        let mut r = Vec::with_capacity(3 * (self.keypoints.len() + self.cloud.len()) + x.len());
        for k in self.keypoints {
            let s = k.weight.sqrt();
            r.extend(((joints[k.joint] - k.position) * s).to_array());
        }
        let s = cfg.point_weight.sqrt();
        for (p, (i, n)) in self.cloud.iter().zip(pairs) {
            let v = self.model.posed_vertex(*i as usize, &pose.betas, &kin);
            r.push(n.dot(v - *p) * s);
        }
        let body = 6..self.layout.first_beta();
        r.extend(x[body.clone()].iter().map(|t| t * cfg.pose_prior.sqrt()));
        if let Some(prev) = &self.prev {
            r.extend(
                x.iter()
                    .zip(prev)
                    .take(body.end)
                    .map(|(a, b)| (a - b) * cfg.temporal.sqrt()),
            );
        }
        r.extend(x[body.end..].iter().map(|b| b * cfg.shape_prior.sqrt()));
        Ok(r)
    }

    /// ∂r/∂x of [`Self::residuals`] at `x`, row by row in the same order.
    fn jacobian(&self, x: &[f64], pairs: &[(u32, DVec3)]) -> Result<Mat<f64>> {
        let cfg = self.cfg;
        let pose = self.layout.unpack(x, &self.init.betas);
        let kin = self.model.kinematics(&pose)?;
        let d = PoseDerivatives::new(self.model, &pose, &kin, self.layout.betas);
        let n = x.len();
        debug_assert_eq!(d.len(), n);
        let body = self.layout.first_beta();
        let priors = (body - 6) + self.prev.as_ref().map_or(0, |_| body) + (n - body);
        let rows = 3 * self.keypoints.len() + self.cloud.len() + priors;
        let mut jac = Mat::<f64>::zeros(rows, n);
        let mut dx = vec![DVec3::ZERO; n];
        let mut row = 0;
        for k in self.keypoints {
            let s = k.weight.sqrt();
            d.joint(k.joint, &mut dx);
            for (c, v) in dx.iter().enumerate() {
                for a in 0..3 {
                    jac[(row + a, c)] = s * v[a];
                }
            }
            row += 3;
        }
        let s = cfg.point_weight.sqrt();
        for (i, normal) in pairs {
            let i = *i as usize;
            d.vertex(i, self.model.rest_vertex(i, &pose.betas, &kin), &mut dx);
            for (c, v) in dx.iter().enumerate() {
                jac[(row, c)] = s * normal.dot(*v);
            }
            row += 1;
        }
        // The priors are linear: one constant per row.
        let mut diagonal = |columns: std::ops::Range<usize>, weight: f64| {
            for c in columns {
                jac[(row, c)] = weight.sqrt();
                row += 1;
            }
        };
        diagonal(6..body, cfg.pose_prior);
        if self.prev.is_some() {
            diagonal(0..body, cfg.temporal);
        }
        diagonal(body..n, cfg.shape_prior);
        Ok(jac)
    }

    /// One Levenberg–Marquardt iteration from `x` with damping `mu`; returns whether it moved.
    fn lm_step(&self, x: &mut Vec<f64>, mu: &mut f64) -> Result<bool> {
        let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
        let n = x.len();
        let pairs = self.associate(x)?;
        let r0 = self.residuals(x, &pairs)?;
        let c0 = cost(&r0);
        let jac = self.jacobian(x, &pairs)?;
        let jt = jac.transpose();
        let h = jt * &jac;
        let mut g = Mat::<f64>::zeros(n, 1);
        for c in 0..n {
            g[(c, 0)] = (0..r0.len()).map(|row| jac[(row, c)] * r0[row]).sum();
        }
        for _ in 0..10 {
            let mut damped = h.clone();
            for c in 0..n {
                damped[(c, c)] += *mu * (h[(c, c)] + 1e-9);
            }
            let Ok(llt) = damped.llt(faer::Side::Lower) else {
                *mu *= 10.0;
                continue;
            };
            let step = llt.solve(&g);
            let candidate: Vec<f64> = (0..n).map(|c| x[c] - step[(c, 0)]).collect();
            let c1 = cost(&self.residuals(&candidate, &pairs)?);
            if c1 < c0 {
                let change = (0..n).map(|c| step[(c, 0)].abs()).fold(0.0, f64::max);
                *x = candidate;
                *mu = (*mu / 3.0).max(1e-9);
                return Ok(change > 1e-9);
            }
            *mu *= 4.0;
        }
        Ok(false)
    }

    /// The fitted pose at `x` and its residual errors.
    fn report(&self, x: &[f64], iterations: usize) -> Result<Fit> {
        let pose = self.layout.unpack(x, &self.init.betas);
        let kin = self.model.kinematics(&pose)?;
        let joints = BodyModel::posed_joints(&kin);
        let rms = |sq: Vec<f64>| {
            (!sq.is_empty()).then(|| (sq.iter().sum::<f64>() / sq.len() as f64).sqrt())
        };
        let keypoint_rmse_m = rms(self
            .keypoints
            .iter()
            .map(|k| joints[k.joint].distance_squared(k.position))
            .collect());
        let pairs = self.associate(x)?;
        let point_rmse_m = rms(self
            .cloud
            .iter()
            .zip(&pairs)
            .map(|(p, (i, n))| {
                n.dot(self.model.posed_vertex(*i as usize, &pose.betas, &kin) - *p)
                    .powi(2)
            })
            .collect());
        Ok(Fit {
            pose,
            keypoint_rmse_m,
            point_rmse_m,
            iterations,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::open_body;

    /// OpenBody with pose blend shapes added (it has none), so that every term of the
    /// derivatives is exercised.
    fn body_with_pose_blend_shapes() -> BodyModel {
        let mut m = open_body();
        let mut rng = fastrand::Rng::with_seed(3);
        let n = m.n_vertices() * 3 * 9 * (m.n_joints() - 1);
        m.pose_dirs = (0..n).map(|_| 0.02 * (rng.f64() - 0.5)).collect();
        m.validate().expect("a valid model");
        m
    }

    fn pose(model: &BodyModel, seed: u64, max: f64) -> BodyPose {
        let mut rng = fastrand::Rng::with_seed(seed);
        let mut v = || DVec3::new(rng.f64() - 0.5, rng.f64() - 0.5, rng.f64() - 0.5) * 2.0;
        BodyPose {
            betas: vec![0.3, -0.2],
            body_pose: (1..model.n_joints()).map(|_| v() * max).collect(),
            global_orient: v() * 1.5,
            transl: DVec3::new(0.2, -0.1, 2.5),
        }
    }

    #[test]
    fn the_jacobian_matches_central_differences_of_the_residuals() {
        let cases = [
            (open_body(), false, 0.0),
            (open_body(), true, 0.6),
            (body_with_pose_blend_shapes(), true, 0.6),
            (body_with_pose_blend_shapes(), false, 1.2),
        ];
        for (case, (model, fit_betas, max)) in cases.iter().enumerate() {
            let at = pose(model, 10 + case as u64, *max);
            let observed = model
                .pose(&pose(model, 20 + case as u64, 0.3))
                .expect("poses");
            let keypoints: Vec<Keypoint> = [0, 4, 15, 20, 23]
                .iter()
                .map(|&joint| Keypoint {
                    joint,
                    position: observed.joints[joint],
                    weight: 0.5 + joint as f64 * 0.1,
                })
                .collect();
            let cfg = FitConfig {
                fit_betas: *fit_betas,
                temporal: 0.3,
                point_weight: 2.0,
                point_samples: 200,
                ..FitConfig::default()
            };
            let layout = Layout {
                joints: model.n_joints(),
                betas: if *fit_betas { model.n_betas } else { 0 },
            };
            let previous = pose(model, 30, 0.2);
            let problem = Problem {
                model,
                layout,
                keypoints: &keypoints,
                cloud: observed.vertices.iter().step_by(28).copied().collect(),
                init: &at,
                prev: Some(layout.pack(&previous)),
                cfg: &cfg,
            };
            let x = layout.pack(&at);
            let pairs = problem.associate(&x).expect("associates");
            let analytic = problem.jacobian(&x, &pairs).expect("differentiates");
            let eps = 1e-6;
            let mut worst = 0.0f64;
            for c in 0..x.len() {
                let mut xp = x.clone();
                xp[c] += eps;
                let rp = problem.residuals(&xp, &pairs).expect("residuals");
                xp[c] -= 2.0 * eps;
                let rm = problem.residuals(&xp, &pairs).expect("residuals");
                assert_eq!(rp.len(), analytic.nrows());
                for (row, (a, b)) in rp.iter().zip(&rm).enumerate() {
                    let fd = (a - b) / (2.0 * eps);
                    worst = worst.max((analytic[(row, c)] - fd).abs());
                }
            }
            assert!(worst < 1e-7, "case {case}: worst difference {worst:e}");
        }
    }
}
