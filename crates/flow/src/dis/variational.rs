//! Variational refinement (§2.3 of Kroeger et al., after Brox et al. 2004): the densified flow
//! is refined by minimising δ·Ψ(brightness constancy) + γ·Ψ(gradient constancy) +
//! α·Ψ(|∇u|² + |∇v|²) with Ψ(s²) = √(s² + ε²), linearised around the current flow and solved
//! by fixed-point iterations with red–black SOR inside.

use rayon::prelude::*;

use crate::plane::Plane;

/// Weights and iteration counts of the refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariationalConfig {
    /// Smoothness weight α.
    pub alpha: f32,
    /// Gradient-constancy weight γ.
    pub gamma: f32,
    /// Brightness-constancy weight δ.
    pub delta: f32,
    /// Fixed-point (re-linearisation of the robust weights) iterations; 0 disables.
    pub fixed_point_iterations: usize,
    /// SOR sweeps per fixed-point iteration.
    pub sor_iterations: usize,
    /// SOR relaxation factor.
    pub omega: f32,
}

impl Default for VariationalConfig {
    fn default() -> Self {
        Self {
            alpha: 20.0,
            gamma: 10.0,
            delta: 5.0,
            fixed_point_iterations: 5,
            sor_iterations: 5,
            omega: 1.6,
        }
    }
}

const EPS2: f32 = 1e-6;
/// Keeps the data-term normalisation finite on flat image regions.
const ZETA2: f32 = 0.01;

/// The linearised data term of every pixel, fixed during one refinement call.
struct DataTerm {
    ix: Vec<f32>,
    iy: Vec<f32>,
    it: Vec<f32>,
    ixx: Vec<f32>,
    ixy: Vec<f32>,
    iyy: Vec<f32>,
    ixt: Vec<f32>,
    iyt: Vec<f32>,
    /// Normalisations β_I, β_G (0 where the warp leaves the image).
    bi: Vec<f32>,
    bg: Vec<f32>,
}

impl DataTerm {
    fn new(i0: &Plane, i1: &Plane, u: &[f32], v: &[f32]) -> Self {
        let (w, h) = (i0.w, i0.h);
        let (g0x, g0y) = i0.gradients();
        let (g0xx, g0xy) = g0x.gradients();
        let (_, g0yy) = g0y.gradients();
        let (g1x, g1y) = i1.gradients();
        let (g1xx, g1xy) = g1x.gradients();
        let (_, g1yy) = g1y.gradients();
        let n = w * h;
        let mut d = Self {
            ix: vec![0.0; n],
            iy: vec![0.0; n],
            it: vec![0.0; n],
            ixx: vec![0.0; n],
            ixy: vec![0.0; n],
            iyy: vec![0.0; n],
            ixt: vec![0.0; n],
            iyt: vec![0.0; n],
            bi: vec![0.0; n],
            bg: vec![0.0; n],
        };
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let (fx, fy) = (x as f32 + u[i], y as f32 + v[i]);
                if fx < 0.0 || fy < 0.0 || fx > (w - 1) as f32 || fy > (h - 1) as f32 {
                    continue;
                }
                let w1x = g1x.sample(fx, fy);
                let w1y = g1y.sample(fx, fy);
                d.ix[i] = 0.5 * (g0x.data[i] + w1x);
                d.iy[i] = 0.5 * (g0y.data[i] + w1y);
                d.it[i] = i1.sample(fx, fy) - i0.data[i];
                d.ixx[i] = 0.5 * (g0xx.data[i] + g1xx.sample(fx, fy));
                d.ixy[i] = 0.5 * (g0xy.data[i] + g1xy.sample(fx, fy));
                d.iyy[i] = 0.5 * (g0yy.data[i] + g1yy.sample(fx, fy));
                d.ixt[i] = w1x - g0x.data[i];
                d.iyt[i] = w1y - g0y.data[i];
                d.bi[i] = 1.0 / (d.ix[i].powi(2) + d.iy[i].powi(2) + ZETA2);
                d.bg[i] =
                    1.0 / (d.ixx[i].powi(2) + 2.0 * d.ixy[i].powi(2) + d.iyy[i].powi(2) + ZETA2);
            }
        }
        d
    }
}

/// Refines the flow (u, v) of a `w × h` level in place.
pub(crate) fn refine(i0: &Plane, i1: &Plane, flow: &mut [[f32; 2]], cfg: &VariationalConfig) {
    if cfg.fixed_point_iterations == 0 {
        return;
    }
    let (w, h) = (i0.w, i0.h);
    let n = w * h;
    let u: Vec<f32> = flow.iter().map(|f| f[0]).collect();
    let v: Vec<f32> = flow.iter().map(|f| f[1]).collect();
    let data = DataTerm::new(i0, i1, &u, &v);
    let (mut du, mut dv) = (vec![0.0f32; n], vec![0.0f32; n]);
    // Per-pixel 2×2 system (A, b) and smoothness weights ψ_S, rebuilt each fixed point.
    let mut a11 = vec![0.0f32; n];
    let mut a12 = vec![0.0f32; n];
    let mut a22 = vec![0.0f32; n];
    let mut b1 = vec![0.0f32; n];
    let mut b2 = vec![0.0f32; n];
    let mut psi = vec![0.0f32; n];
    for _ in 0..cfg.fixed_point_iterations {
        for i in 0..n {
            let (x, y) = (i % w, i / w);
            let (ix, iy, it) = (data.ix[i], data.iy[i], data.it[i]);
            let (ixx, ixy, iyy) = (data.ixx[i], data.ixy[i], data.iyy[i]);
            let eb = it + ix * du[i] + iy * dv[i];
            let ex = data.ixt[i] + ixx * du[i] + ixy * dv[i];
            let ey = data.iyt[i] + ixy * du[i] + iyy * dv[i];
            let wi = cfg.delta * data.bi[i] * 0.5 / (data.bi[i] * eb * eb + EPS2).sqrt();
            let wg =
                cfg.gamma * data.bg[i] * 0.5 / (data.bg[i] * (ex * ex + ey * ey) + EPS2).sqrt();
            a11[i] = wi * ix * ix + wg * (ixx * ixx + ixy * ixy);
            a12[i] = wi * ix * iy + wg * (ixx * ixy + ixy * iyy);
            a22[i] = wi * iy * iy + wg * (ixy * ixy + iyy * iyy);
            b1[i] = -(wi * ix * it + wg * (ixx * data.ixt[i] + ixy * data.iyt[i]));
            b2[i] = -(wi * iy * it + wg * (ixy * data.ixt[i] + iyy * data.iyt[i]));
            // Forward differences of the refined flow for the smoothness weight.
            let (xr, yd) = ((x + 1).min(w - 1), (y + 1).min(h - 1));
            let (jr, jd) = (y * w + xr, yd * w + x);
            let gu = [u[jr] + du[jr] - u[i] - du[i], u[jd] + du[jd] - u[i] - du[i]];
            let gv = [v[jr] + dv[jr] - v[i] - dv[i], v[jd] + dv[jd] - v[i] - dv[i]];
            let s = gu[0] * gu[0] + gu[1] * gu[1] + gv[0] * gv[0] + gv[1] * gv[1];
            psi[i] = cfg.alpha * 0.5 / (s + EPS2).sqrt();
        }
        let system = System {
            w,
            h,
            u: &u,
            v: &v,
            a11: &a11,
            a12: &a12,
            a22: &a22,
            b1: &b1,
            b2: &b2,
            psi: &psi,
            omega: cfg.omega,
        };
        for _ in 0..cfg.sor_iterations {
            for colour in 0..2 {
                system.sweep(&mut du, &mut dv, colour);
            }
        }
    }
    for (i, f) in flow.iter_mut().enumerate() {
        *f = [u[i] + du[i], v[i] + dv[i]];
    }
}

/// The linear system of one fixed-point iteration.
struct System<'a> {
    w: usize,
    h: usize,
    u: &'a [f32],
    v: &'a [f32],
    a11: &'a [f32],
    a12: &'a [f32],
    a22: &'a [f32],
    b1: &'a [f32],
    b2: &'a [f32],
    psi: &'a [f32],
    omega: f32,
}

impl System<'_> {
    /// One SOR sweep over the pixels of one colour ((x + y) mod 2): they only depend on the
    /// other colour, so rows update in parallel and the result is deterministic.
    fn sweep(&self, du: &mut [f32], dv: &mut [f32], colour: usize) {
        let w = self.w;
        let (old_u, old_v) = (du.to_vec(), dv.to_vec());
        du.par_chunks_mut(w)
            .zip(dv.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (ru, rv))| {
                for x in ((y + colour) % 2..w).step_by(2) {
                    let i = y * w + x;
                    let (mut sw, mut su, mut sv) = (0.0f32, 0.0f32, 0.0f32);
                    let mut add = |j: usize| {
                        let p = 0.5 * (self.psi[i] + self.psi[j]);
                        sw += p;
                        su += p * (self.u[j] + old_u[j] - self.u[i]);
                        sv += p * (self.v[j] + old_v[j] - self.v[i]);
                    };
                    if x > 0 {
                        add(i - 1);
                    }
                    if x + 1 < w {
                        add(i + 1);
                    }
                    if y > 0 {
                        add(i - w);
                    }
                    if y + 1 < self.h {
                        add(i + w);
                    }
                    let cu = (self.b1[i] + su - self.a12[i] * rv[x]) / (self.a11[i] + sw);
                    ru[x] += self.omega * (cu - ru[x]);
                    let cv = (self.b2[i] + sv - self.a12[i] * ru[x]) / (self.a22[i] + sw);
                    rv[x] += self.omega * (cv - rv[x]);
                }
            });
    }
}
