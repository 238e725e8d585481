//! Foreground objects as unknowns of the stage-2 solve (eq. 14).
//!
//! Each foreground object `k` (an item, a human) gets a rigid correction `A_k`, so that its
//! residuals see the pose `A_k · model_from_obs` where the background's see
//! `model_from_obs`: the object mapped at the stage-1 pose may sit a little off where the
//! frame shows it. A Gaussian prior of standard deviation σ holds each `A_k` at the identity
//! (the object as mapped). σ → 0 ties the foreground to the world, as a static part of the
//! scene; σ → ∞ frees it, and its pixels then say nothing of the camera. The corrections are
//! eliminated from the normal equations (Schur complement), so the camera's 6×6 system keeps
//! its size whatever the number of objects.

use splat_core::{Pose, Twist};

use crate::align::NormalEquations;

/// A 6×6 matrix, row-major.
pub(crate) type Mat6 = [[f64; 6]; 6];

/// How far the stage-2 solve may move a foreground object off where its map put it
/// (`[tracking.foreground_prior]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectPrior {
    /// Standard deviation of the correction's translation, metres; 0 fixes the objects.
    pub sigma_m: f64,
    /// Standard deviation of the correction's rotation, radians; 0 fixes the objects.
    pub sigma_rad: f64,
}

impl Default for ObjectPrior {
    fn default() -> Self {
        Self {
            sigma_m: 0.01,
            sigma_rad: 0.01,
        }
    }
}

impl ObjectPrior {
    /// Whether the objects are fixed (no correction is solved for).
    pub fn is_fixed(&self) -> bool {
        !(self.sigma_m > 0.0 && self.sigma_rad > 0.0)
    }

    /// The prior's precision per twist component (ρ, φ).
    pub(crate) fn precision(&self) -> [f64; 6] {
        let (t, r) = (self.sigma_m.powi(-2), self.sigma_rad.powi(-2));
        [t, t, t, r, r, r]
    }

    /// ½ Σ precision · log(A)² of the corrections.
    pub(crate) fn cost(&self, objects: &[Pose]) -> f64 {
        let p = self.precision();
        objects
            .iter()
            .map(|a| {
                let x = a.log().to_array();
                0.5 * (0..6).map(|i| p[i] * x[i] * x[i]).sum::<f64>()
            })
            .sum()
    }
}

/// The adjoint of `t` on left-perturbation twists (ρ, φ): `t · exp(ξ) · t⁻¹ = exp(Ad ξ)`.
pub(crate) fn adjoint(t: &Pose) -> Mat6 {
    let r = t.rotation_matrix();
    let tr = splat_core::pose::skew(t.translation) * r;
    let mut ad = [[0.0; 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            ad[i][j] = r.col(j)[i];
            ad[i][j + 3] = tr.col(j)[i];
            ad[i + 3][j + 3] = r.col(j)[i];
        }
    }
    ad
}

/// The symmetric H of normal equations that hold its upper triangle.
fn full(eq: &NormalEquations) -> Mat6 {
    let mut a = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            a[i][j] = if j >= i { eq.h[i][j] } else { eq.h[j][i] };
        }
    }
    a
}

fn mul(a: &Mat6, b: &Mat6) -> Mat6 {
    let mut c = [[0.0; 6]; 6];
    for i in 0..6 {
        for k in 0..6 {
            for j in 0..6 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}

fn transpose(a: &Mat6) -> Mat6 {
    let mut t = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            t[i][j] = a[j][i];
        }
    }
    t
}

fn mul_vec(a: &Mat6, x: &[f64; 6]) -> [f64; 6] {
    let mut y = [0.0; 6];
    for i in 0..6 {
        y[i] = (0..6).map(|j| a[i][j] * x[j]).sum();
    }
    y
}

/// LM damping: the diagonal scaled by 1 + μ, and a tiny floor.
fn damp(a: &mut Mat6, mu: f64) {
    for (i, row) in a.iter_mut().enumerate() {
        row[i] = row[i] * (1.0 + mu) + 1e-9;
    }
}

/// The lower Cholesky factor of a symmetric matrix; `None` if not positive definite.
fn cholesky(mut a: Mat6) -> Option<Mat6> {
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
    Some(a)
}

/// Solves `L Lᵀ x = b` with the factor of [`cholesky`].
fn cholesky_solve(l: &Mat6, b: &[f64; 6]) -> [f64; 6] {
    let mut y = [0.0; 6];
    for i in 0..6 {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

/// One damped Gauss–Newton step of the camera and the objects' corrections.
///
/// `eqs[0]` holds the background's residuals and `eqs[1 + k]` object `k`'s, each linearised
/// for the left perturbation of the pose they see (`objects[k] · model_from_obs` for object
/// `k`). Perturbing the camera by ξ moves that pose by `Ad(A_k) ξ`, and the correction by α
/// moves it by α, so the joint system is
/// `[H_b + Σ Adᵀ H_k Ad, Adᵀ H_k; H_k Ad, H_k + Λ] [ξ; α_k] = −[g_b + Σ Adᵀ g_k; g_k + Λ log A_k]`,
/// solved for ξ by the Schur complement of the α blocks. `None` when it is not positive
/// definite.
pub(crate) fn solve(
    eqs: &[NormalEquations],
    objects: &[Pose],
    prior: &ObjectPrior,
    mu: f64,
) -> Option<(Twist, Vec<Twist>)> {
    let (first, rest) = eqs.split_first()?;
    let mut h = full(first);
    let mut g = first.g;
    let lambda = prior.precision();
    // Per object: Adᵀ H_k (the coupling), the factor of its damped block, its gradient.
    let mut blocks = Vec::with_capacity(objects.len());
    for (eq, a) in rest.iter().zip(objects) {
        let ad = adjoint(a);
        let adt = transpose(&ad);
        let hk = full(eq);
        let coupling = mul(&adt, &hk);
        let camera = mul(&coupling, &ad);
        let gk = mul_vec(&adt, &eq.g);
        for i in 0..6 {
            g[i] += gk[i];
            for j in 0..6 {
                h[i][j] += camera[i][j];
            }
        }
        let mut own = hk;
        let log = a.log().to_array();
        let mut grad = eq.g;
        for i in 0..6 {
            own[i][i] += lambda[i];
            grad[i] += lambda[i] * log[i];
        }
        damp(&mut own, mu);
        blocks.push((coupling, cholesky(own)?, grad));
    }
    damp(&mut h, mu);
    // Schur complement: S = H_cc − Σ C H_kk⁻¹ Cᵀ, b = g_c − Σ C H_kk⁻¹ g_k.
    let mut b = g;
    for (coupling, factor, grad) in &blocks {
        let ct = transpose(coupling);
        let mut x = [[0.0; 6]; 6];
        for j in 0..6 {
            let col: [f64; 6] = std::array::from_fn(|i| ct[i][j]);
            let sol = cholesky_solve(factor, &col);
            for i in 0..6 {
                x[i][j] = sol[i];
            }
        }
        let cx = mul(coupling, &x);
        let y = mul_vec(coupling, &cholesky_solve(factor, grad));
        for i in 0..6 {
            b[i] -= y[i];
            for j in 0..6 {
                h[i][j] -= cx[i][j];
            }
        }
    }
    let neg = |v: [f64; 6]| v.map(|x| -x);
    let xi = cholesky_solve(&cholesky(h)?, &neg(b));
    let alphas = blocks
        .iter()
        .map(|(coupling, factor, grad)| {
            let ctx = mul_vec(&transpose(coupling), &xi);
            let rhs: [f64; 6] = std::array::from_fn(|i| -(grad[i] + ctx[i]));
            Twist::from_array(cholesky_solve(factor, &rhs))
        })
        .collect();
    Some((Twist::from_array(xi), alphas))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn pose() -> Pose {
        Pose::exp(Twist {
            rho: DVec3::new(0.3, -0.2, 0.5),
            phi: DVec3::new(0.2, 0.4, -0.3),
        })
    }

    #[test]
    fn the_adjoint_moves_a_perturbation_across_the_pose() {
        let t = pose();
        let xi = [0.01, -0.02, 0.015, 0.02, -0.01, 0.005];
        let lhs = t * Pose::exp(Twist::from_array(xi)) * t.inverse();
        let rhs = Pose::exp(Twist::from_array(mul_vec(&adjoint(&t), &xi)));
        let d = lhs.inverse() * rhs;
        assert!(d.translation.length() < 1e-12 && d.angle_rad() < 1e-12);
    }

    /// A random symmetric positive definite system of one residual block.
    fn equations(seed: u64, n: usize) -> NormalEquations {
        let mut rng = fastrand::Rng::with_seed(seed);
        let mut eq = NormalEquations::default();
        for _ in 0..n {
            let j: [f64; 6] = std::array::from_fn(|_| rng.f64() - 0.5);
            eq.add(&j, rng.f64() - 0.5, 1.0);
        }
        eq
    }

    #[test]
    fn the_schur_step_solves_the_joint_system() {
        let eqs = [equations(1, 40), equations(2, 30), equations(3, 25)];
        let objects = [pose(), Pose::IDENTITY];
        let prior = ObjectPrior {
            sigma_m: 0.5,
            sigma_rad: 0.3,
        };
        let (xi, alphas) = solve(&eqs, &objects, &prior, 0.0).unwrap();
        // The full 18×18 system, assembled directly, holds at the solution.
        let lambda = prior.precision();
        let xi = xi.to_array();
        let mut residual_c = eqs[0].g;
        let hb = full(&eqs[0]);
        for i in 0..6 {
            residual_c[i] += (0..6).map(|j| hb[i][j] * xi[j]).sum::<f64>();
        }
        for (k, a) in objects.iter().enumerate() {
            let ad = adjoint(a);
            let hk = full(&eqs[1 + k]);
            let alpha = alphas[k].to_array();
            // What object k's residuals see: Ad ξ + α.
            let seen: [f64; 6] = std::array::from_fn(|i| mul_vec(&ad, &xi)[i] + alpha[i]);
            let hs = mul_vec(&hk, &seen);
            let log = a.log().to_array();
            for i in 0..6 {
                let own = hs[i] + eqs[1 + k].g[i] + lambda[i] * (log[i] + alpha[i]);
                // With the 1e-9 floor of the damping.
                assert!(own.abs() < 1e-6, "object {k} row {i}: {own}");
            }
            let back = mul_vec(&transpose(&ad), &hs);
            let gk = mul_vec(&transpose(&ad), &eqs[1 + k].g);
            for i in 0..6 {
                residual_c[i] += back[i] + gk[i];
            }
        }
        assert!(residual_c.iter().all(|r| r.abs() < 1e-6), "{residual_c:?}");
    }
}
