//! Gauss–Newton alignment of an observed RGB-D frame to the rendered background (eq. 13).
//!
//! The map is rendered once at the predicted pose (the *model view*: colour, depth, alpha).
//! Every observed pixel with depth is back-projected, moved by the relative motion
//! `model_from_obs`, projected into the model view and compared there: a photometric residual
//! (luminance) and a depth residual, weighted λ_P and λ_D as the paper's loss, each with a
//! Huber kernel. Analytic Jacobians of the warp give the 6×6 normal equations, solved
//! coarse-to-fine with Levenberg–Marquardt damping until the update is below a threshold.
//! Residual terms implement [`ResidualTerm`], the extension point for the optical-flow
//! constraint of eq. 15–17.

use glam::{DVec3, Vec2};
use rayon::prelude::*;
use splat_core::gaussians::NO_TAG;
use splat_core::loss::AppearanceWeights;
use splat_core::{Image, Pose};

use crate::objects::{self, ObjectPrior};
use crate::pyramid::{Bilinear, Level};

/// Accumulated 6×6 normal equations `H ξ = −g` and the robust cost, in f64.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NormalEquations {
    /// JᵀWJ.
    pub h: [[f64; 6]; 6],
    /// JᵀWr.
    pub g: [f64; 6],
    /// Σ robust cost.
    pub cost: f64,
    /// Residuals that contributed.
    pub count: usize,
    /// Contributing residuals within the Huber threshold (robust inliers).
    pub inliers: usize,
}

impl NormalEquations {
    pub(crate) fn add(&mut self, j: &[f64; 6], r: f64, w: f64) {
        self.count(r);
        // The whole square rather than the upper triangle that is read: a loop of fixed
        // length vectorises, and it is the innermost work of every residual.
        for a in 0..6 {
            let wj = w * j[a];
            self.g[a] += wj * r;
            for b in 0..6 {
                self.h[a][b] += wj * j[b];
            }
        }
    }

    /// Counts residual `r` (and whether it is a robust inlier); [`Self::add`] does so too,
    /// and a cost-only pass does nothing else.
    pub(crate) fn count(&mut self, r: f64) {
        self.inliers += usize::from(r.abs() <= HUBER_K);
        self.count += 1;
    }

    pub(crate) fn merge(mut self, o: &NormalEquations) -> Self {
        for a in 0..6 {
            self.g[a] += o.g[a];
            for b in 0..6 {
                self.h[a][b] += o.h[a][b];
            }
        }
        self.cost += o.cost;
        self.count += o.count;
        self.inliers += o.inliers;
        self
    }
}

/// The data a residual term sees at one pyramid level.
pub struct LevelPair<'a> {
    /// Observed frame.
    pub observed: &'a Level,
    /// Rendered model view (depth normalised by alpha, 0 where the map is empty).
    pub model: &'a Level,
    /// The foreground object the model view shows at each pixel (its index among the
    /// solve's objects; [`splat_core::gaussians::NO_TAG`] or any index beyond them is
    /// background); `None`: all background.
    pub objects: Option<&'a Image<u32>>,
}

/// A term of the tracking objective: linearised into normal equations.
pub trait ResidualTerm: Sync {
    /// Normal equations of this term's residuals by what explains them: `[0]` the
    /// background's, for the left perturbation of `model_from_obs`; `[1 + k]` foreground
    /// object `k`'s, which see the pose `objects[k] · model_from_obs` (the object's rigid
    /// correction, [`crate::ObjectPrior`]), for the left perturbation of that pose.
    /// `1 + objects.len()` entries.
    fn linearize_split(
        &self,
        data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations>;

    /// [`Self::linearize_split`] for judging a trial step: the same `cost`, `count` and
    /// `inliers`, bit for bit; `h` and `g` may be left zero. The solver asks for it after a
    /// rejected step, when the next is likely rejected too and its Jacobians would go unused.
    /// By default the whole linearisation.
    fn cost_split(
        &self,
        data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        self.linearize_split(data, model_from_obs, objects)
    }

    /// All of this term's residuals as the background's, for the left perturbation of
    /// `model_from_obs`.
    fn linearize(&self, data: &LevelPair<'_>, model_from_obs: &Pose) -> NormalEquations {
        self.linearize_split(data, model_from_obs, &[])
            .iter()
            .fold(NormalEquations::default(), |a, b| a.merge(b))
    }
}

/// Adds `b` into `a` entry by entry (both `1 + objects` long).
pub(crate) fn merge_split(
    mut a: Vec<NormalEquations>,
    b: &[NormalEquations],
) -> Vec<NormalEquations> {
    for (x, y) in a.iter_mut().zip(b) {
        *x = x.merge(y);
    }
    a
}

/// The object index at the model pixel nearest `uv`, when it is one of `count` objects.
pub(crate) fn object_at(labels: Option<&Image<u32>>, uv: Vec2, count: usize) -> Option<usize> {
    let labels = labels.filter(|_| count > 0)?;
    let (w, h) = labels.size();
    let (x, y) = (uv.x.round(), uv.y.round());
    if !(x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32) {
        return None;
    }
    let k = *labels.get(x as u32, y as u32) as usize;
    (k < count).then_some(k)
}

/// The appearance constraint of eq. 13 as residuals: λ_P·photometric + λ_D·depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotometricDepthTerm {
    /// λ_P weights the photometric residuals, λ_D the depth residuals.
    pub weights: AppearanceWeights,
    /// Noise scale σ of the photometric residual (luminance units).
    pub huber_intensity: f64,
    /// Noise scale σ of the depth residual, metres at 1 m (scaled by depth², the Kinect noise).
    pub huber_depth_m: f64,
    /// Observed pixels are sampled every `stride` pixels in x and y.
    pub stride: u32,
}

impl Default for PhotometricDepthTerm {
    fn default() -> Self {
        Self {
            weights: AppearanceWeights::default(),
            huber_intensity: 0.04,
            huber_depth_m: 0.02,
            stride: 1,
        }
    }
}

/// Huber threshold on noise-normalised residuals (95 % efficiency for Gaussian noise).
pub(crate) const HUBER_K: f64 = 1.345;

/// Huber weight for residual r with threshold k.
pub(crate) fn huber(r: f64, k: f64) -> (f64, f64) {
    let a = r.abs();
    if a <= k {
        (1.0, 0.5 * r * r)
    } else {
        (k / a, k * (a - 0.5 * k))
    }
}

impl ResidualTerm for PhotometricDepthTerm {
    fn linearize_split(
        &self,
        data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        self.accumulate::<true>(data, model_from_obs, objects)
    }

    fn cost_split(
        &self,
        data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        self.accumulate::<false>(data, model_from_obs, objects)
    }
}

impl PhotometricDepthTerm {
    /// The residuals' normal equations, or with `JACOBIANS = false` their cost and counts
    /// alone, summed in the same order so that both give the same cost bit for bit.
    fn accumulate<const JACOBIANS: bool>(
        &self,
        data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        let obs = data.observed;
        let model = data.model;
        let ko = obs.intrinsics;
        let km = model.intrinsics;
        let r = model_from_obs.rotation_matrix();
        let t = model_from_obs.translation;
        let (w, h) = obs.depth.size();
        let rows: Vec<u32> = (0..h).step_by(self.stride as usize).collect();
        let empty = vec![NormalEquations::default(); 1 + objects.len()];
        let parts: Vec<Vec<NormalEquations>> = rows
            .par_chunks(8)
            .map(|chunk| {
                let mut eqs = empty.clone();
                for &y in chunk {
                    for x in (0..w).step_by(self.stride as usize) {
                        let d = *obs.depth.get(x, y);
                        if !(d > 0.0) {
                            continue;
                        }
                        let p_obs = ko.unproject(Vec2::new(x as f32, y as f32), d).as_dvec3();
                        let mut p = r * p_obs + t;
                        if p.z < 0.05 {
                            continue;
                        }
                        let mut uv = km.project(p.as_vec3());
                        // A foreground object's pixel sees the pose its correction moves.
                        let object = object_at(data.objects, uv, objects.len());
                        if let Some(k) = object {
                            p = objects[k].transform_point(p);
                            if p.z < 0.05 {
                                continue;
                            }
                            uv = km.project(p.as_vec3());
                        }
                        let eq = &mut eqs[object.map_or(0, |k| k + 1)];
                        // One set of interpolation weights serves all six model images.
                        let Some(at) = Bilinear::at(km.width, km.height, uv.x, uv.y) else {
                            continue;
                        };
                        let Some(d_m) = at.sample_depth(&model.depth) else {
                            continue;
                        };
                        let i_m = at.sample(&model.intensity);
                        // Residuals are divided by their noise scale so that the two kinds
                        // are commensurable and one Huber threshold (1.345σ) serves both.
                        // Photometric: I_m(π(p)) − I_o(x).
                        let si = self.huber_intensity;
                        let r_i = f64::from(i_m - *obs.intensity.get(x, y)) / si;
                        let (wi, ci) = huber(r_i, HUBER_K);
                        // Depth: D_m(π(p)) − p_z, its noise growing with depth².
                        let sigma = self.huber_depth_m * (p.z * p.z).max(0.25);
                        let r_d = (f64::from(d_m) - p.z) / sigma;
                        let (wd, cd) = huber(r_d, HUBER_K);
                        // ∂(u, v)/∂p and ∂p/∂ξ = [I | −[p]×] for the left perturbation.
                        let (fx, fy) = (f64::from(km.fx), f64::from(km.fy));
                        let iz = 1.0 / p.z;
                        let du = DVec3::new(fx * iz, 0.0, -fx * p.x * iz * iz);
                        let dv = DVec3::new(0.0, fy * iz, -fy * p.y * iz * iz);
                        let jac = |grad: DVec3| -> [f64; 6] {
                            // d/dξ of f(p): grad·[I | −[p]×] = [grad, p × grad].
                            let rot = p.cross(grad);
                            [grad.x, grad.y, grad.z, rot.x, rot.y, rot.z]
                        };
                        if JACOBIANS {
                            let gx = f64::from(at.sample(&model.grad_x));
                            let gy = f64::from(at.sample(&model.grad_y));
                            let gi = (du * gx + dv * gy) / si;
                            eq.add(&jac(gi), r_i, self.weights.lambda_p * wi);
                        } else {
                            eq.count(r_i);
                        }
                        eq.cost += self.weights.lambda_p * ci;
                        if JACOBIANS {
                            let dgx = f64::from(at.sample(&model.depth_grad_x));
                            let dgy = f64::from(at.sample(&model.depth_grad_y));
                            let gd = (du * dgx + dv * dgy - DVec3::Z) / sigma;
                            eq.add(&jac(gd), r_d, self.weights.lambda_d * wd);
                        } else {
                            eq.count(r_d);
                        }
                        eq.cost += self.weights.lambda_d * cd;
                    }
                }
                eqs
            })
            .collect();
        parts.iter().fold(empty, |a, b| merge_split(a, b))
    }
}

/// How the solver stops.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Iteration cap per pyramid level (a safeguard; convergence usually stops first).
    pub max_iterations: usize,
    /// A level stops when the camera update's translation (m) and rotation (rad) norms are both
    /// below this. The objects' corrections of [`align_with_objects`] are not waited for: they
    /// are nuisance unknowns that let the foreground's pixels count without their map errors
    /// pulling the camera, and with a human in view they kept moving by 10⁻⁴–10⁻³ for 15–20
    /// more iterations per level after the camera had stopped (docs/tracking.md).
    pub min_update: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            min_update: 1e-5,
        }
    }
}

/// Outcome of an alignment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    /// Relative motion from the observed camera to the model camera.
    pub model_from_obs: Pose,
    /// Iterations over all levels.
    pub iterations: usize,
    /// Robust inliers (|r| ≤ 1.345σ) at the finest level, as a fraction of the residuals the
    /// observed pixels with depth could give.
    pub inlier_ratio: f64,
    /// Mean robust cost per residual at the finest level.
    pub mean_cost: f64,
}

/// Aligns the observed pyramid to the model pyramid (both finest first), coarse to fine.
pub fn align(
    observed: &[Level],
    model: &[Level],
    terms: &[&dyn ResidualTerm],
    solver: &SolverConfig,
) -> Alignment {
    align_with_objects(
        observed,
        model,
        None,
        terms,
        solver,
        &ObjectPrior::default(),
    )
    .0
}

/// [`align`] with the foreground objects `labels` marks (per level, finest first) as
/// unknowns of the solve beside the camera, each held at where its map put it by `prior`
/// ([`crate::objects`]); returns the alignment and each object's correction, as far as it got
/// when the camera's steps stopped ([`SolverConfig::min_update`]).
pub fn align_with_objects(
    observed: &[Level],
    model: &[Level],
    labels: Option<&[Image<u32>]>,
    terms: &[&dyn ResidualTerm],
    solver: &SolverConfig,
    prior: &ObjectPrior,
) -> (Alignment, Vec<Pose>) {
    let count = match labels {
        Some(l) if !prior.is_fixed() => l
            .first()
            .and_then(|l| l.as_slice().iter().filter(|&&k| k != NO_TAG).max())
            .map_or(0, |&k| k as usize + 1),
        _ => 0,
    };
    let mut pose = Pose::IDENTITY;
    let mut objects = vec![Pose::IDENTITY; count];
    let mut iterations = 0;
    let mut last = NormalEquations::default();
    for level in (0..observed.len().min(model.len())).rev() {
        let pair = LevelPair {
            observed: &observed[level],
            model: &model[level],
            objects: labels.and_then(|l| l.get(level)),
        };
        // The terms' normal equations, or with `jacobians = false` their cost alone.
        let eval = |p: &Pose, objects: &[Pose], jacobians: bool| {
            terms.iter().fold(
                vec![NormalEquations::default(); 1 + objects.len()],
                |acc, t| {
                    let eqs = if jacobians {
                        t.linearize_split(&pair, p, objects)
                    } else {
                        t.cost_split(&pair, p, objects)
                    };
                    merge_split(acc, &eqs)
                },
            )
        };
        // The mean robust cost per residual, the objects' prior included.
        let mean = |eqs: &[NormalEquations], objects: &[Pose]| {
            let all = eqs
                .iter()
                .fold(NormalEquations::default(), |a, b| a.merge(b));
            (
                (all.cost + prior.cost(objects)) / all.count.max(1) as f64,
                all,
            )
        };
        let mut eqs = eval(&pose, &objects, true);
        let mut mu = 1e-4;
        // After a rejected step the next, more damped one is often rejected too (on Bonn
        // `crowd`, a level's rejections come in runs of several): it is judged on the cost
        // alone, and linearised only once accepted. The accepted steps, and so the results,
        // are the same as with every trial linearised.
        let mut rejected = false;
        for _ in 0..solver.max_iterations {
            iterations += 1;
            let Some((step, steps)) = objects::solve(&eqs, &objects, prior, mu) else {
                break;
            };
            let candidate = pose.perturbed(step);
            let moved: Vec<Pose> = objects
                .iter()
                .zip(&steps)
                .map(|(a, s)| a.perturbed(*s))
                .collect();
            let next = eval(&candidate, &moved, !rejected);
            // Accept only steps that lower the mean robust cost (LM).
            let (now, _) = mean(&eqs, &objects);
            let (after, all) = mean(&next, &moved);
            if all.count > 0 && after <= now {
                eqs = if rejected {
                    eval(&candidate, &moved, true)
                } else {
                    next
                };
                pose = candidate;
                objects = moved;
                rejected = false;
                mu = (mu * 0.3).max(1e-7);
                if step.rho.length() < solver.min_update && step.phi.length() < solver.min_update {
                    break;
                }
            } else {
                rejected = true;
                mu *= 10.0;
                if mu > 1e4 {
                    break;
                }
            }
        }
        last = eqs
            .iter()
            .fold(NormalEquations::default(), |a, b| a.merge(b));
    }
    let valid = observed[0]
        .depth
        .as_slice()
        .iter()
        .filter(|d| **d > 0.0)
        .count()
        .max(1);
    let alignment = Alignment {
        model_from_obs: pose,
        iterations,
        // Two residuals (photometric + depth) per observed pixel with depth.
        inlier_ratio: last.inliers as f64 / (2 * valid) as f64,
        mean_cost: last.cost / last.count.max(1) as f64,
    };
    (alignment, objects)
}
