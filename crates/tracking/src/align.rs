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
use splat_core::loss::AppearanceWeights;
use splat_core::{Pose, Twist};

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
        self.inliers += usize::from(r.abs() <= HUBER_K);
        for a in 0..6 {
            self.g[a] += w * j[a] * r;
            for b in a..6 {
                self.h[a][b] += w * j[a] * j[b];
            }
        }
        self.count += 1;
    }

    fn merge(mut self, o: &NormalEquations) -> Self {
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
}

/// A term of the tracking objective: linearised at `model_from_obs` into normal equations.
pub trait ResidualTerm: Sync {
    /// Normal equations of this term for the left perturbation of `model_from_obs`.
    fn linearize(&self, data: &LevelPair<'_>, model_from_obs: &Pose) -> NormalEquations;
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
    fn linearize(&self, data: &LevelPair<'_>, model_from_obs: &Pose) -> NormalEquations {
        let obs = data.observed;
        let model = data.model;
        let ko = obs.intrinsics;
        let km = model.intrinsics;
        let r = model_from_obs.rotation_matrix();
        let t = model_from_obs.translation;
        let (w, h) = obs.depth.size();
        let rows: Vec<u32> = (0..h).step_by(self.stride as usize).collect();
        let parts: Vec<NormalEquations> = rows
            .par_chunks(8)
            .map(|chunk| {
                let mut eq = NormalEquations::default();
                for &y in chunk {
                    for x in (0..w).step_by(self.stride as usize) {
                        let d = *obs.depth.get(x, y);
                        if !(d > 0.0) {
                            continue;
                        }
                        let p_obs = ko.unproject(Vec2::new(x as f32, y as f32), d).as_dvec3();
                        let p = r * p_obs + t;
                        if p.z < 0.05 {
                            continue;
                        }
                        let uv = km.project(p.as_vec3());
                        // One set of interpolation weights serves all six model images.
                        let Some(at) = Bilinear::at(km.width, km.height, uv.x, uv.y) else {
                            continue;
                        };
                        let Some(d_m) = at.sample_depth(&model.depth) else {
                            continue;
                        };
                        let i_m = at.sample(&model.intensity);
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
                        // Photometric: I_m(π(p)) − I_o(x).
                        let gx = f64::from(at.sample(&model.grad_x));
                        let gy = f64::from(at.sample(&model.grad_y));
                        // Residuals are divided by their noise scale so that the two kinds
                        // are commensurable and one Huber threshold (1.345σ) serves both.
                        let si = self.huber_intensity;
                        let r_i = f64::from(i_m - *obs.intensity.get(x, y)) / si;
                        let (wi, ci) = huber(r_i, HUBER_K);
                        eq.add(
                            &jac((du * gx + dv * gy) / si),
                            r_i,
                            self.weights.lambda_p * wi,
                        );
                        eq.cost += self.weights.lambda_p * ci;
                        // Depth: D_m(π(p)) − p_z, its noise growing with depth².
                        let dgx = f64::from(at.sample(&model.depth_grad_x));
                        let dgy = f64::from(at.sample(&model.depth_grad_y));
                        let sigma = self.huber_depth_m * (p.z * p.z).max(0.25);
                        let r_d = (f64::from(d_m) - p.z) / sigma;
                        let (wd, cd) = huber(r_d, HUBER_K);
                        let gd = (du * dgx + dv * dgy - DVec3::Z) / sigma;
                        eq.add(&jac(gd), r_d, self.weights.lambda_d * wd);
                        eq.cost += self.weights.lambda_d * cd;
                    }
                }
                eq
            })
            .collect();
        parts
            .iter()
            .fold(NormalEquations::default(), |a, b| a.merge(b))
    }
}

/// Solves (H + μ·diag(H)) ξ = −g by Cholesky; `None` if not positive definite.
fn solve(eq: &NormalEquations, mu: f64) -> Option<[f64; 6]> {
    let mut a = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            a[i][j] = if j >= i { eq.h[i][j] } else { eq.h[j][i] };
        }
        a[i][i] *= 1.0 + mu;
        a[i][i] += 1e-9;
    }
    // Cholesky in place (lower).
    for j in 0..6 {
        let mut s = a[j][j];
        for k in 0..j {
            s -= a[j][k] * a[j][k];
        }
        if !(s > 0.0) {
            return None;
        }
        a[j][j] = s.sqrt();
        for i in j + 1..6 {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / a[j][j];
        }
    }
    let mut y = [0.0; 6];
    for i in 0..6 {
        let mut s = -eq.g[i];
        for k in 0..i {
            s -= a[i][k] * y[k];
        }
        y[i] = s / a[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= a[k][i] * x[k];
        }
        x[i] = s / a[i][i];
    }
    Some(x)
}

/// How the solver stops.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Iteration cap per pyramid level (a safeguard; convergence usually stops first).
    pub max_iterations: usize,
    /// Stop when the update's translation (m) and rotation (rad) norms are both below this.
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
    let mut pose = Pose::IDENTITY;
    let mut iterations = 0;
    let mut last = NormalEquations::default();
    for level in (0..observed.len().min(model.len())).rev() {
        let pair = LevelPair {
            observed: &observed[level],
            model: &model[level],
        };
        let eval = |p: &Pose| {
            terms.iter().fold(NormalEquations::default(), |acc, t| {
                acc.merge(&t.linearize(&pair, p))
            })
        };
        let mut eq = eval(&pose);
        let mut mu = 1e-4;
        for _ in 0..solver.max_iterations {
            iterations += 1;
            let Some(xi) = solve(&eq, mu) else { break };
            let step = Twist::from_array(xi);
            let candidate = pose.perturbed(step);
            let next = eval(&candidate);
            // Accept only steps that lower the mean robust cost (LM).
            let mean = |e: &NormalEquations| e.cost / e.count.max(1) as f64;
            if next.count > 0 && mean(&next) <= mean(&eq) {
                pose = candidate;
                eq = next;
                mu = (mu * 0.3).max(1e-7);
                if step.rho.length() < solver.min_update && step.phi.length() < solver.min_update {
                    break;
                }
            } else {
                mu *= 10.0;
                if mu > 1e4 {
                    break;
                }
            }
        }
        last = eq;
    }
    let valid = observed[0]
        .depth
        .as_slice()
        .iter()
        .filter(|d| **d > 0.0)
        .count()
        .max(1);
    Alignment {
        model_from_obs: pose,
        iterations,
        // Two residuals (photometric + depth) per observed pixel with depth.
        inlier_ratio: last.inliers as f64 / (2 * valid) as f64,
        mean_cost: last.cost / last.count.max(1) as f64,
    }
}
