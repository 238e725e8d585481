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

/// The linearised data term of one pixel, fixed during one refinement call; all zero
/// where the warp leaves the image (no data term there).
#[derive(Clone, Copy, Default)]
struct Data {
    ix: f32,
    iy: f32,
    it: f32,
    ixx: f32,
    ixy: f32,
    iyy: f32,
    ixt: f32,
    iyt: f32,
    /// Normalisations β_I, β_G.
    bi: f32,
    bg: f32,
}

/// Derivatives of one image used by the data term.
struct Derivatives {
    x: Plane,
    y: Plane,
    xx: Plane,
    xy: Plane,
    yy: Plane,
}

impl Derivatives {
    fn new(p: &Plane) -> Self {
        let (x, y) = p.gradients();
        let (xx, xy) = x.gradients();
        let (_, yy) = y.gradients();
        Self { x, y, xx, xy, yy }
    }
}

fn data_terms(i0: &Plane, i1: &Plane, flow: &[[f32; 2]]) -> Vec<Data> {
    let (w, h) = (i0.w, i0.h);
    let (d0, d1) = rayon::join(|| Derivatives::new(i0), || Derivatives::new(i1));
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let (fx, fy) = (x as f32 + flow[i][0], y as f32 + flow[i][1]);
            if fx < 0.0 || fy < 0.0 || fx > (w - 1) as f32 || fy > (h - 1) as f32 {
                return Data::default();
            }
            // One set of bilinear weights for the six warped quantities.
            let b = Bilinear::new(fx, fy, w, h);
            let w1x = b.sample(&d1.x);
            let w1y = b.sample(&d1.y);
            let ix = 0.5 * (d0.x.data[i] + w1x);
            let iy = 0.5 * (d0.y.data[i] + w1y);
            let ixx = 0.5 * (d0.xx.data[i] + b.sample(&d1.xx));
            let ixy = 0.5 * (d0.xy.data[i] + b.sample(&d1.xy));
            let iyy = 0.5 * (d0.yy.data[i] + b.sample(&d1.yy));
            Data {
                ix,
                iy,
                it: b.sample(i1) - i0.data[i],
                ixx,
                ixy,
                iyy,
                ixt: w1x - d0.x.data[i],
                iyt: w1y - d0.y.data[i],
                bi: 1.0 / (ix * ix + iy * iy + ZETA2),
                bg: 1.0 / (ixx * ixx + 2.0 * ixy * ixy + iyy * iyy + ZETA2),
            }
        })
        .collect()
}

/// Bilinear interpolation at a point inside a `w × h` grid, reusable across planes.
struct Bilinear {
    i00: usize,
    dx: usize,
    dy: usize,
    w: [f32; 4],
}

impl Bilinear {
    fn new(x: f32, y: f32, w: usize, h: usize) -> Self {
        let (x0, y0) = (x as usize, y as usize);
        let (ax, ay) = (x - x0 as f32, y - y0 as f32);
        Self {
            i00: y0 * w + x0,
            dx: usize::from(x0 + 1 < w),
            dy: if y0 + 1 < h { w } else { 0 },
            w: [
                (1.0 - ax) * (1.0 - ay),
                ax * (1.0 - ay),
                (1.0 - ax) * ay,
                ax * ay,
            ],
        }
    }

    #[inline]
    fn sample(&self, p: &Plane) -> f32 {
        let d = &p.data;
        let i = self.i00;
        self.w[0] * d[i]
            + self.w[1] * d[i + self.dx]
            + self.w[2] * d[i + self.dy]
            + self.w[3] * d[i + self.dy + self.dx]
    }
}

/// Refines the flow (u, v) of a `w × h` level in place.
pub(crate) fn refine(i0: &Plane, i1: &Plane, flow: &mut [[f32; 2]], cfg: &VariationalConfig) {
    if cfg.fixed_point_iterations == 0 {
        return;
    }
    let (w, h) = (i0.w, i0.h);
    let data = data_terms(i0, i1, flow);
    let mut system = System::new(w, h, flow);
    let mut d = vec![[0.0f32; 2]; system.len()];
    for _ in 0..cfg.fixed_point_iterations {
        system.linearize(&data, &d, cfg);
        for _ in 0..cfg.sor_iterations {
            for colour in 0..2 {
                system.sweep(&mut d, colour, cfg.omega);
            }
        }
    }
    for (y, row) in flow.chunks_mut(w).enumerate() {
        for (x, f) in row.iter_mut().enumerate() {
            let d = d[system.at(x, y)];
            *f = [f[0] + d[0], f[1] + d[1]];
        }
    }
}

/// One padded row of increments.
type Row = Vec<[f32; 2]>;

/// The linear system of one fixed-point iteration in the increments d = (du, dv):
/// per pixel `A d + Σ_q p_q (d_p − d_q) = c`, with p_q the smoothness weight of the edge
/// to neighbour q.
///
/// Everything lives on the level grid padded by one cell of zeros: edges into the padding
/// have weight 0, so no pixel needs a border test.
struct System {
    w: usize,
    h: usize,
    /// Padded row length, w + 2.
    stride: usize,
    /// The flow being refined, padded.
    base: Vec<[f32; 2]>,
    /// Weight of the edge from a cell to its right and its lower neighbour.
    right: Vec<f32>,
    down: Vec<f32>,
    /// Inverted diagonal `A + Σ p`, off-diagonal A₁₂, constant side c.
    inv_diag: Vec<[f32; 2]>,
    a12: Vec<f32>,
    c: Vec<[f32; 2]>,
}

impl System {
    fn new(w: usize, h: usize, flow: &[[f32; 2]]) -> Self {
        let stride = w + 2;
        let n = stride * (h + 2);
        let mut base = vec![[0.0f32; 2]; n];
        for (y, row) in flow.chunks(w).enumerate() {
            base[(y + 1) * stride + 1..(y + 1) * stride + 1 + w].copy_from_slice(row);
        }
        Self {
            w,
            h,
            stride,
            base,
            right: vec![0.0; n],
            down: vec![0.0; n],
            inv_diag: vec![[0.0; 2]; n],
            a12: vec![0.0; n],
            c: vec![[0.0; 2]; n],
        }
    }

    fn len(&self) -> usize {
        self.base.len()
    }

    /// Padded index of pixel (x, y).
    fn at(&self, x: usize, y: usize) -> usize {
        (y + 1) * self.stride + x + 1
    }

    /// Robust weights at the current increments, then the system they define.
    fn linearize(&mut self, data: &[Data], d: &[[f32; 2]], cfg: &VariationalConfig) {
        let (w, h, s) = (self.w, self.h, self.stride);
        let base = &self.base;
        let flow = |i: usize| [base[i][0] + d[i][0], base[i][1] + d[i][1]];
        // Smoothness weight per pixel from forward differences of the refined flow (the
        // last row and column difference against themselves).
        let mut psi = vec![0.0f32; self.len()];
        psi.par_chunks_mut(s)
            .enumerate()
            .skip(1)
            .take(h)
            .for_each(|(py, row)| {
                for x in 0..w {
                    let i = py * s + x + 1;
                    let f = flow(i);
                    let fr = flow(if x + 1 < w { i + 1 } else { i });
                    let fd = flow(if py < h { i + s } else { i });
                    let g = (fr[0] - f[0]).powi(2)
                        + (fd[0] - f[0]).powi(2)
                        + (fr[1] - f[1]).powi(2)
                        + (fd[1] - f[1]).powi(2);
                    row[x + 1] = cfg.alpha * 0.5 / (g + EPS2).sqrt();
                }
            });
        // Edges into the padding keep weight 0.
        self.right
            .par_chunks_mut(s)
            .zip(self.down.par_chunks_mut(s))
            .enumerate()
            .skip(1)
            .take(h)
            .for_each(|(py, (r, dn))| {
                for x in 1..=w {
                    let i = py * s + x;
                    r[x] = if x < w {
                        0.5 * (psi[i] + psi[i + 1])
                    } else {
                        0.0
                    };
                    dn[x] = if py < h {
                        0.5 * (psi[i] + psi[i + s])
                    } else {
                        0.0
                    };
                }
            });
        let (right, down) = (&self.right, &self.down);
        self.inv_diag
            .par_chunks_mut(s)
            .zip(self.a12.par_chunks_mut(s))
            .zip(self.c.par_chunks_mut(s))
            .enumerate()
            .skip(1)
            .take(h)
            .for_each(|(py, ((inv, a12), c))| {
                for x in 1..=w {
                    let i = py * s + x;
                    let Data {
                        ix,
                        iy,
                        it,
                        ixx,
                        ixy,
                        iyy,
                        ixt,
                        iyt,
                        bi,
                        bg,
                    } = data[(py - 1) * w + x - 1];
                    let [du, dv] = d[i];
                    let eb = it + ix * du + iy * dv;
                    let ex = ixt + ixx * du + ixy * dv;
                    let ey = iyt + ixy * du + iyy * dv;
                    let wi = cfg.delta * bi * 0.5 / (bi * eb * eb + EPS2).sqrt();
                    let wg = cfg.gamma * bg * 0.5 / (bg * (ex * ex + ey * ey) + EPS2).sqrt();
                    // Σ_q p_q (base_q − base_p) over the four neighbours, and Σ_q p_q.
                    let p = [right[i], right[i - 1], down[i], down[i - s]];
                    let q = [i + 1, i - 1, i + s, i - s];
                    let sw = p.iter().sum::<f32>();
                    let (mut su, mut sv) = (0.0f32, 0.0f32);
                    for (p, q) in p.iter().zip(q) {
                        su += p * (base[q][0] - base[i][0]);
                        sv += p * (base[q][1] - base[i][1]);
                    }
                    let a11 = wi * ix * ix + wg * (ixx * ixx + ixy * ixy);
                    let a22 = wi * iy * iy + wg * (ixy * ixy + iyy * iyy);
                    a12[x] = wi * ix * iy + wg * (ixx * ixy + ixy * iyy);
                    inv[x] = [1.0 / (a11 + sw + EPS2), 1.0 / (a22 + sw + EPS2)];
                    c[x] = [
                        su - (wi * ix * it + wg * (ixx * ixt + ixy * iyt)),
                        sv - (wi * iy * it + wg * (ixy * ixt + iyy * iyt)),
                    ];
                }
            });
    }

    /// One SOR sweep over the pixels of one colour ((x + y) mod 2). Those read only pixels of
    /// the other colour, so the image is cut into bands of rows updated in parallel, each
    /// reading a copy of the row just outside it (which this sweep does not change): the
    /// result equals the sequential sweep.
    fn sweep(&self, d: &mut [[f32; 2]], colour: usize, omega: f32) {
        let (h, s) = (self.h, self.stride);
        // Bands of padded rows 1..=h; small levels run as one band.
        let band = if h * s < 20_000 {
            h
        } else {
            h.div_ceil(rayon::current_num_threads().max(1) * 2)
        };
        let interior = &mut d[s..(h + 1) * s];
        let copies: Vec<(Row, Row)> = (0..h)
            .step_by(band)
            .map(|y0| {
                let y1 = (y0 + band).min(h);
                // Padded rows y0 and y1 + 1 bound band [y0 + 1, y1]; the interior slice
                // starts at padded row 1, the padding rows are all zero.
                let above = if y0 == 0 {
                    vec![[0.0; 2]; s]
                } else {
                    interior[(y0 - 1) * s..y0 * s].to_vec()
                };
                let below = if y1 == h {
                    vec![[0.0; 2]; s]
                } else {
                    interior[y1 * s..(y1 + 1) * s].to_vec()
                };
                (above, below)
            })
            .collect();
        interior
            .par_chunks_mut(band * s)
            .zip(copies.par_iter())
            .enumerate()
            .for_each(|(b, (rows, (above, below)))| {
                let n_rows = rows.len() / s;
                for r in 0..n_rows {
                    let py = b * band + r + 1;
                    let (before, rest) = rows.split_at_mut(r * s);
                    let (row, after) = rest.split_at_mut(s);
                    let up = if r > 0 {
                        &before[(r - 1) * s..]
                    } else {
                        &above[..]
                    };
                    let dn = if r + 1 < n_rows {
                        &after[..s]
                    } else {
                        &below[..]
                    };
                    self.update_row(py, row, up, dn, colour, omega);
                }
            });
    }

    /// SOR update of the pixels of one colour in padded row `py`.
    fn update_row(
        &self,
        py: usize,
        row: &mut [[f32; 2]],
        up: &[[f32; 2]],
        dn: &[[f32; 2]],
        colour: usize,
        omega: f32,
    ) {
        let s = self.stride;
        let o = py * s;
        // Pixel x sits in padded column x + 1 and has colour (x + py − 1) mod 2.
        let first = 1 + (colour + py + 1) % 2;
        for x in (first..=self.w).step_by(2) {
            let i = o + x;
            let (pr, pl, pd, pu) = (
                self.right[i],
                self.right[i - 1],
                self.down[i],
                self.down[i - s],
            );
            let nu = pr * row[x + 1][0] + pl * row[x - 1][0] + pd * dn[x][0] + pu * up[x][0];
            let nv = pr * row[x + 1][1] + pl * row[x - 1][1] + pd * dn[x][1] + pu * up[x][1];
            let [c1, c2] = self.c[i];
            let [i11, i22] = self.inv_diag[i];
            let a12 = self.a12[i];
            let cu = (c1 + nu - a12 * row[x][1]) * i11;
            row[x][0] += omega * (cu - row[x][0]);
            let cv = (c2 + nv - a12 * row[x][0]) * i22;
            row[x][1] += omega * (cv - row[x][1]);
        }
    }
}
