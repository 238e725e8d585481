//! Variational refinement (§2.3 of Kroeger et al., after Brox et al. 2004): the densified flow
//! is refined by minimising δ·Ψ(brightness constancy) + γ·Ψ(gradient constancy) +
//! α·Ψ(|∇u|² + |∇v|²) with Ψ(s²) = √(s² + ε²), linearised around the current flow and solved
//! by fixed-point iterations with red–black SOR inside.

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

/// The two images and their derivatives, from which the data term of any pixel follows.
struct DataTerms<'a> {
    i0: &'a Plane,
    i1: &'a Plane,
    d0: Derivatives,
    d1: Derivatives,
}

impl<'a> DataTerms<'a> {
    fn new(i0: &'a Plane, i1: &'a Plane) -> Self {
        let (d0, d1) = rayon::join(|| Derivatives::new(i0), || Derivatives::new(i1));
        Self { i0, i1, d0, d1 }
    }

    /// The data term of pixel (x, y) at flow `f`.
    fn at(&self, x: usize, y: usize, f: [f32; 2]) -> Data {
        let (i0, i1, d0, d1) = (self.i0, self.i1, &self.d0, &self.d1);
        let (w, h) = (i0.w, i0.h);
        let i = y * w + x;
        let (fx, fy) = (x as f32 + f[0], y as f32 + f[1]);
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
    }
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
    let terms = DataTerms::new(i0, i1);
    let grid = RedBlack::new(i0.w, i0.h);
    let (red, black) = rayon::join(
        || Cells::new(grid, 0, flow, &terms),
        || Cells::new(grid, 1, flow, &terms),
    );
    let mut colours = [red, black];
    let mut psi = [0, 1].map(|_| vec![0.0f32; grid.len()]);
    let mut equations = [0, 1].map(|_| Equations::new(grid.len()));
    for _ in 0..cfg.fixed_point_iterations {
        // Robust weights at the current increments, then the system they define. Each
        // colour's are computed from both colours' values, so the two run in parallel.
        let [red, black] = &colours;
        let [psi_red, psi_black] = &mut psi;
        rayon::join(
            || red.smoothness(black, grid, 0, cfg, psi_red),
            || black.smoothness(red, grid, 1, cfg, psi_black),
        );
        let [eq_red, eq_black] = &mut equations;
        rayon::join(
            || red.equations(black, [&psi[0], &psi[1]], grid, 0, cfg, eq_red),
            || black.equations(red, [&psi[1], &psi[0]], grid, 1, cfg, eq_black),
        );
        for _ in 0..cfg.sor_iterations {
            for c in 0..2 {
                let [red, black] = &mut colours;
                let (mine, other) = if c == 0 {
                    (red, &*black)
                } else {
                    (black, &*red)
                };
                mine.sweep(other, &equations[c], grid, c, cfg.omega);
            }
        }
    }
    for (y, row) in flow.chunks_mut(grid.w).enumerate() {
        for (x, f) in row.iter_mut().enumerate() {
            let (c, i) = grid.cell(x, y);
            *f = [f[0] + colours[c].u[i], f[1] + colours[c].v[i]];
        }
    }
}

/// Cells processed together: packed rows hold a multiple of it, so that the row loops run
/// over whole fixed-size lanes and vectorise.
const LANES: usize = 8;

/// `LANES` values of `s` from `k`.
#[inline(always)]
fn lane(s: &[f32], k: usize) -> [f32; LANES] {
    let mut a = [0.0; LANES];
    a.copy_from_slice(&s[k..k + LANES]);
    a
}

/// The red–black layout of a `w × h` level. The pixels of colour (x + y) mod 2 are packed
/// row by row at column x / 2, so that a pass over one colour reads and writes contiguous
/// memory and vectorises. A pixel's four neighbours all have the other colour: in its row
/// at packed columns k + o and k − 1 + o (right and left, o = x mod 2), above and below at
/// column k.
///
/// Every packed row has an inert cell on either side and the grid an inert row above and
/// below: their data and edge masks are zero, so no pixel needs a border test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct RedBlack {
    w: usize,
    h: usize,
    /// Packed row length: ⌈w / 2⌉ cells rounded up to whole lanes, and the two inert ones.
    stride: usize,
}

impl RedBlack {
    fn new(w: usize, h: usize) -> Self {
        Self {
            w,
            h,
            stride: w.div_ceil(2).next_multiple_of(LANES) + 2,
        }
    }

    /// Cells per colour, inert ones included.
    fn len(&self) -> usize {
        self.stride * (self.h + 2)
    }

    /// Colour and packed cell of pixel (x, y).
    #[inline]
    fn cell(&self, x: usize, y: usize) -> (usize, usize) {
        ((x + y) % 2, (y + 1) * self.stride + 1 + x / 2)
    }

    /// The cells of colour `c` in row `y`, inert ones included, and the offset o of their
    /// neighbours in the other colour's row.
    fn row(&self, c: usize, y: usize) -> (std::ops::Range<usize>, usize) {
        let first = (y + 1) * self.stride + 1;
        (first..first + self.stride - 2, (c + y) % 2)
    }

    /// The other colour's values at the right, left, lower and upper neighbours of a row's
    /// cells.
    fn neighbours<'a>(
        &self,
        a: &'a [f32],
        cells: &std::ops::Range<usize>,
        o: usize,
    ) -> [&'a [f32]; 4] {
        let (first, n, s) = (cells.start, cells.len(), self.stride);
        [
            &a[first + o..][..n],
            &a[first + o - 1..][..n],
            &a[first + s..][..n],
            &a[first - s..][..n],
        ]
    }
}

/// The linearised data terms of one colour's cells (see [`Data`]).
struct DataCells {
    ix: Vec<f32>,
    iy: Vec<f32>,
    it: Vec<f32>,
    ixx: Vec<f32>,
    ixy: Vec<f32>,
    iyy: Vec<f32>,
    ixt: Vec<f32>,
    iyt: Vec<f32>,
    bi: Vec<f32>,
    bg: Vec<f32>,
}

/// The cells of one colour: what stays fixed over the refinement, and the increments.
struct Cells {
    /// The flow being refined.
    base_u: Vec<f32>,
    base_v: Vec<f32>,
    data: DataCells,
    /// 1 where the right, left, lower and upper neighbour lies in the image, else 0.
    inside: [Vec<f32>; 4],
    /// Increments d = (du, dv).
    u: Vec<f32>,
    v: Vec<f32>,
}

/// The equations of one colour's cells in one fixed-point iteration: per pixel
/// `A d + Σ_q p_q (d_p − d_q) = c`, with p_q the smoothness weight of the edge to neighbour q.
struct Equations {
    /// Weights of the edges to the right, left, lower and upper neighbour.
    edges: [Vec<f32>; 4],
    /// Inverted diagonal `A + Σ p` per component, off-diagonal A₁₂, constant side c.
    inv_u: Vec<f32>,
    inv_v: Vec<f32>,
    a12: Vec<f32>,
    cu: Vec<f32>,
    cv: Vec<f32>,
}

impl Equations {
    fn new(len: usize) -> Self {
        let zeros = || vec![0.0f32; len];
        Self {
            edges: [zeros(), zeros(), zeros(), zeros()],
            inv_u: zeros(),
            inv_v: zeros(),
            a12: zeros(),
            cu: zeros(),
            cv: zeros(),
        }
    }
}

impl Cells {
    /// The cells of colour `c` for refining `flow` (row-major).
    fn new(grid: RedBlack, c: usize, flow: &[[f32; 2]], terms: &DataTerms<'_>) -> Self {
        let zeros = || vec![0.0f32; grid.len()];
        let mut cells = Self {
            base_u: zeros(),
            base_v: zeros(),
            data: DataCells {
                ix: zeros(),
                iy: zeros(),
                it: zeros(),
                ixx: zeros(),
                ixy: zeros(),
                iyy: zeros(),
                ixt: zeros(),
                iyt: zeros(),
                bi: zeros(),
                bg: zeros(),
            },
            inside: [zeros(), zeros(), zeros(), zeros()],
            u: zeros(),
            v: zeros(),
        };
        let (w, h) = (grid.w, grid.h);
        for y in 0..h {
            for x in ((c + y) % 2..w).step_by(2) {
                let (p, (_, i)) = (y * w + x, grid.cell(x, y));
                [cells.base_u[i], cells.base_v[i]] = flow[p];
                let d = &mut cells.data;
                let e = terms.at(x, y, flow[p]);
                (d.ix[i], d.iy[i], d.it[i]) = (e.ix, e.iy, e.it);
                (d.ixx[i], d.ixy[i], d.iyy[i]) = (e.ixx, e.ixy, e.iyy);
                (d.ixt[i], d.iyt[i], d.bi[i], d.bg[i]) = (e.ixt, e.iyt, e.bi, e.bg);
                let inside = [x + 1 < w, x > 0, y + 1 < h, y > 0];
                for (m, inside) in cells.inside.iter_mut().zip(inside) {
                    m[i] = f32::from(u8::from(inside));
                }
            }
        }
        cells
    }

    /// Smoothness weight of every cell from forward differences of the refined flow (the
    /// last row and column difference against themselves), `other` the other colour.
    fn smoothness(
        &self,
        other: &Self,
        grid: RedBlack,
        c: usize,
        cfg: &VariationalConfig,
        psi: &mut [f32],
    ) {
        for y in 0..grid.h {
            let (cells, o) = grid.row(c, y);
            let n = cells.len();
            let [bur, _, bud, _] = grid.neighbours(&other.base_u, &cells, o);
            let [bvr, _, bvd, _] = grid.neighbours(&other.base_v, &cells, o);
            let [ur, _, ud, _] = grid.neighbours(&other.u, &cells, o);
            let [vr, _, vd, _] = grid.neighbours(&other.v, &cells, o);
            let (mr, md) = (
                &self.inside[0][cells.clone()],
                &self.inside[2][cells.clone()],
            );
            let (bu, bv) = (&self.base_u[cells.clone()], &self.base_v[cells.clone()]);
            let (u, v) = (&self.u[cells.clone()], &self.v[cells.clone()]);
            let psi = &mut psi[cells];
            for k in 0..n {
                let (fu, fv) = (bu[k] + u[k], bv[k] + v[k]);
                let (dur, dud) = (bur[k] + ur[k] - fu, bud[k] + ud[k] - fu);
                let (dvr, dvd) = (bvr[k] + vr[k] - fv, bvd[k] + vd[k] - fv);
                let g =
                    mr[k] * dur * dur + md[k] * dud * dud + mr[k] * dvr * dvr + md[k] * dvd * dvd;
                psi[k] = cfg.alpha * 0.5 / (g + EPS2).sqrt();
            }
        }
    }

    /// The equations at the current increments and smoothness weights `psi` (these cells',
    /// the other colour's).
    fn equations(
        &self,
        other: &Self,
        psi: [&[f32]; 2],
        grid: RedBlack,
        c: usize,
        cfg: &VariationalConfig,
        eq: &mut Equations,
    ) {
        for y in 0..grid.h {
            let (cells, o) = grid.row(c, y);
            let n = cells.len();
            let [qr, ql, qd, qu] = grid.neighbours(psi[1], &cells, o);
            let [bur, bul, bud, buu] = grid.neighbours(&other.base_u, &cells, o);
            let [bvr, bvl, bvd, bvu] = grid.neighbours(&other.base_v, &cells, o);
            let [mr, ml, md, mu] = self.inside.each_ref().map(|m| &m[cells.clone()]);
            let psi = &psi[0][cells.clone()];
            let (bu, bv) = (&self.base_u[cells.clone()], &self.base_v[cells.clone()]);
            let (u, v) = (&self.u[cells.clone()], &self.v[cells.clone()]);
            let d = &self.data;
            let (ix, iy, it) = (
                &d.ix[cells.clone()],
                &d.iy[cells.clone()],
                &d.it[cells.clone()],
            );
            let (ixx, ixy) = (&d.ixx[cells.clone()], &d.ixy[cells.clone()]);
            let (iyy, ixt) = (&d.iyy[cells.clone()], &d.ixt[cells.clone()]);
            let (iyt, bi, bg) = (
                &d.iyt[cells.clone()],
                &d.bi[cells.clone()],
                &d.bg[cells.clone()],
            );
            let [er, el, ed, eu] = &mut eq.edges;
            let (er, el) = (&mut er[cells.clone()], &mut el[cells.clone()]);
            let (ed, eu) = (&mut ed[cells.clone()], &mut eu[cells.clone()]);
            let (inv_u, inv_v) = (&mut eq.inv_u[cells.clone()], &mut eq.inv_v[cells.clone()]);
            let (a12, cu) = (&mut eq.a12[cells.clone()], &mut eq.cu[cells.clone()]);
            let cv = &mut eq.cv[cells];
            for k0 in (0..n).step_by(LANES) {
                // Whole lanes in local arrays: the loop below then vectorises.
                let at = |s: &[f32]| lane(s, k0);
                let [qr, ql, qd, qu] = [qr, ql, qd, qu].map(at);
                let [bur, bul, bud, buu] = [bur, bul, bud, buu].map(at);
                let [bvr, bvl, bvd, bvu] = [bvr, bvl, bvd, bvu].map(at);
                let [mr, ml, md, mu] = [mr, ml, md, mu].map(at);
                let [psi, bu, bv, u, v] = [psi, bu, bv, u, v].map(at);
                let [ix, iy, it, ixx, ixy] = [ix, iy, it, ixx, ixy].map(at);
                let [iyy, ixt, iyt, bi, bg] = [iyy, ixt, iyt, bi, bg].map(at);
                let mut out = [[0.0f32; LANES]; 9];
                for k in 0..LANES {
                    // Edge weights to the right, left, lower and upper neighbour (0 off the
                    // image).
                    let pr = mr[k] * (0.5 * (psi[k] + qr[k]));
                    let pl = ml[k] * (0.5 * (psi[k] + ql[k]));
                    let pd = md[k] * (0.5 * (psi[k] + qd[k]));
                    let pu = mu[k] * (0.5 * (psi[k] + qu[k]));
                    let sw = pr + pl + pd + pu;
                    // Σ_q p_q (base_q − base_p) over the neighbours.
                    let su = pr * (bur[k] - bu[k])
                        + pl * (bul[k] - bu[k])
                        + pd * (bud[k] - bu[k])
                        + pu * (buu[k] - bu[k]);
                    let sv = pr * (bvr[k] - bv[k])
                        + pl * (bvl[k] - bv[k])
                        + pd * (bvd[k] - bv[k])
                        + pu * (bvu[k] - bv[k]);
                    let (du, dv) = (u[k], v[k]);
                    let eb = it[k] + ix[k] * du + iy[k] * dv;
                    let ex = ixt[k] + ixx[k] * du + ixy[k] * dv;
                    let ey = iyt[k] + ixy[k] * du + iyy[k] * dv;
                    let wi = cfg.delta * bi[k] * 0.5 / (bi[k] * eb * eb + EPS2).sqrt();
                    let wg = cfg.gamma * bg[k] * 0.5 / (bg[k] * (ex * ex + ey * ey) + EPS2).sqrt();
                    let a11 = wi * ix[k] * ix[k] + wg * (ixx[k] * ixx[k] + ixy[k] * ixy[k]);
                    let a22 = wi * iy[k] * iy[k] + wg * (ixy[k] * ixy[k] + iyy[k] * iyy[k]);
                    let a12 = wi * ix[k] * iy[k] + wg * (ixx[k] * ixy[k] + ixy[k] * iyy[k]);
                    let cu = su - (wi * ix[k] * it[k] + wg * (ixx[k] * ixt[k] + ixy[k] * iyt[k]));
                    let cv = sv - (wi * iy[k] * it[k] + wg * (ixy[k] * ixt[k] + iyy[k] * iyt[k]));
                    let cell = [
                        pr,
                        pl,
                        pd,
                        pu,
                        a12,
                        1.0 / (a11 + sw + EPS2),
                        1.0 / (a22 + sw + EPS2),
                        cu,
                        cv,
                    ];
                    for (o, v) in out.iter_mut().zip(cell) {
                        o[k] = v;
                    }
                }
                let targets = [&mut *er, el, ed, eu, a12, inv_u, inv_v, cu, cv];
                for (t, o) in targets.into_iter().zip(&out) {
                    t[k0..k0 + LANES].copy_from_slice(o);
                }
            }
        }
    }

    /// One SOR sweep over these cells, `other` the other colour. The cells read only the
    /// other colour's, so the order within the sweep does not matter. It runs on one
    /// thread: splitting the rows of the largest level over two threads measured no faster.
    fn sweep(&mut self, other: &Self, eq: &Equations, grid: RedBlack, c: usize, omega: f32) {
        for y in 0..grid.h {
            let (cells, o) = grid.row(c, y);
            let n = cells.len();
            let [ur, ul, ud, uu] = grid.neighbours(&other.u, &cells, o);
            let [vr, vl, vd, vu] = grid.neighbours(&other.v, &cells, o);
            let [pr, pl, pd, pu] = eq.edges.each_ref().map(|e| &e[cells.clone()]);
            let (iu, iv) = (&eq.inv_u[cells.clone()], &eq.inv_v[cells.clone()]);
            let a12 = &eq.a12[cells.clone()];
            let (cu, cv) = (&eq.cu[cells.clone()], &eq.cv[cells.clone()]);
            let (u, v) = (&mut self.u[cells.clone()], &mut self.v[cells]);
            for k in 0..n {
                let nu = pr[k] * ur[k] + pl[k] * ul[k] + pd[k] * ud[k] + pu[k] * uu[k];
                let nv = pr[k] * vr[k] + pl[k] * vl[k] + pd[k] * vd[k] + pu[k] * vu[k];
                let gu = (cu[k] + nu - a12[k] * v[k]) * iu[k];
                u[k] += omega * (gu - u[k]);
                let gv = (cv[k] + nv - a12[k] * u[k]) * iv[k];
                v[k] += omega * (gv - v[k]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pixel's neighbour slices hold the pixel to its right, left, below and above,
    /// for both colours and both parities of the width.
    #[test]
    fn red_black_neighbours_are_the_pixels_around() {
        for (w, h) in [(7, 5), (8, 4), (19, 3)] {
            let grid = RedBlack::new(w, h);
            // Each colour's cells hold their pixel's index + 1; inert cells 0.
            let mut ids = [vec![0.0f32; grid.len()], vec![0.0f32; grid.len()]];
            for y in 0..h {
                for x in 0..w {
                    let (c, i) = grid.cell(x, y);
                    ids[c][i] = (y * w + x + 1) as f32;
                }
            }
            for y in 0..h {
                for x in 0..w {
                    let (c, i) = grid.cell(x, y);
                    let (cells, o) = grid.row(c, y);
                    assert!(cells.contains(&i));
                    let k = i - cells.start;
                    let got = grid.neighbours(&ids[1 - c], &cells, o).map(|n| n[k]);
                    let id = |x: usize, y: usize| (y * w + x + 1) as f32;
                    let want = [
                        (x + 1 < w).then(|| id(x + 1, y)),
                        (x > 0).then(|| id(x - 1, y)),
                        (y + 1 < h).then(|| id(x, y + 1)),
                        (y > 0).then(|| id(x, y - 1)),
                    ];
                    for (g, want) in got.iter().zip(want) {
                        // Off the image the read lands on an inert cell.
                        assert_eq!(*g, want.unwrap_or(0.0), "{w}×{h} pixel ({x}, {y})");
                    }
                }
            }
        }
    }

    /// On a smooth image pair shifted by 0.6 px, 10 × 20 iterations bring a flow that starts
    /// 0.18 px off to within 0.05 px of the shift (0.032 measured), bit for bit repeatably.
    #[test]
    fn refinement_moves_an_offset_flow_to_the_shift() {
        let (w, h) = (37, 29);
        let image = |shift: f32| {
            let mut p = Plane::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    let (xs, ys) = (x as f32 - shift, y as f32);
                    p.data[y * w + x] = 128.0
                        + 60.0 * (0.3 * xs).sin() * (0.25 * ys).cos()
                        + 20.0 * (0.11 * xs + 0.2 * ys).sin();
                }
            }
            p
        };
        let (i0, i1) = (image(0.0), image(0.6));
        let cfg = VariationalConfig {
            fixed_point_iterations: 10,
            sor_iterations: 20,
            ..VariationalConfig::default()
        };
        let start = vec![[0.45f32, 0.1]; w * h];
        let mut a = start.clone();
        refine(&i0, &i1, &mut a, &cfg);
        let mut b = start;
        refine(&i0, &i1, &mut b, &cfg);
        assert_eq!(a, b);
        // Away from the border (where the warp leaves the image).
        let mut worst = 0.0f32;
        for y in 3..h - 3 {
            for x in 3..w - 3 {
                let f = a[y * w + x];
                worst = worst.max((f[0] - 0.6).hypot(f[1]));
            }
        }
        assert!(
            worst < 0.05,
            "largest error {worst} px (started 0.18 px off)"
        );
    }
}
