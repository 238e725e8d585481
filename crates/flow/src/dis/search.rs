//! Inverse search (§2.1 of Kroeger et al.): every patch of a regular grid on I0 finds its
//! displacement in I1 by inverse-compositional Gauss–Newton on the patch SSD, starting from
//! the coarser level's flow or a neighbour's result (spatial propagation).

use rayon::prelude::*;

use crate::plane::Plane;

/// One pyramid level's inputs to the search.
pub(crate) struct SearchLevel<'a> {
    pub i0: &'a Plane,
    /// I1 with `border` pixels of replicated border.
    pub i1: &'a Plane,
    pub gx: &'a Plane,
    pub gy: &'a Plane,
    pub border: usize,
}

/// The patch grid and each patch's displacement.
pub(crate) struct PatchFlow {
    pub size: usize,
    pub xs: Vec<usize>,
    pub ys: Vec<usize>,
    /// Row-major over (ys, xs).
    pub flow: Vec<[f32; 2]>,
}

/// Top-left corners of patches of `size` every `stride` pixels, the last flush with the end.
pub(crate) fn positions(len: usize, size: usize, stride: usize) -> Vec<usize> {
    if len < size {
        return Vec::new();
    }
    let mut v: Vec<usize> = (0..=len - size).step_by(stride.max(1)).collect();
    if v.last() != Some(&(len - size)) {
        v.push(len - size);
    }
    v
}

/// Where a patch displaced by `u` sits in the padded I1: the integer corner of the patch
/// origin and the bilinear weights that every pixel of the patch shares (the patch moves by a
/// single translation). Clamped so the whole patch stays inside the padding.
pub(crate) struct Placement {
    pub x0: usize,
    pub y0: usize,
    pub w: [f32; 4],
}

impl Placement {
    pub(crate) fn new(
        i1: &Plane,
        border: usize,
        ps: usize,
        (px, py): (usize, usize),
        u: [f32; 2],
    ) -> Self {
        let b = border as f32;
        let fx = (px as f32 + b + u[0]).clamp(0.0, (i1.w - ps - 1) as f32);
        let fy = (py as f32 + b + u[1]).clamp(0.0, (i1.h - ps - 1) as f32);
        let (x0, y0) = (fx as usize, fy as usize);
        let (ax, ay) = (fx - x0 as f32, fy - y0 as f32);
        Self {
            x0,
            y0,
            w: [
                (1.0 - ax) * (1.0 - ay),
                ax * (1.0 - ay),
                (1.0 - ax) * ay,
                ax * ay,
            ],
        }
    }
}

/// One patch of the grid: its level, template and corner.
struct Patch<'a> {
    level: &'a SearchLevel<'a>,
    tpl: &'a Template,
    px: usize,
    py: usize,
    ps: usize,
}

/// A patch's template (mean removed), centred gradients and inverse Hessian.
struct Template {
    t: Vec<f32>,
    jx: Vec<f32>,
    jy: Vec<f32>,
    h_inv: [f32; 3],
}

impl Template {
    fn new(level: &SearchLevel<'_>, px: usize, py: usize, ps: usize) -> Option<Self> {
        let n = ps * ps;
        let (mut t, mut jx, mut jy) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for y in py..py + ps {
            let row = y * level.i0.w;
            t.extend_from_slice(&level.i0.data[row + px..row + px + ps]);
            jx.extend_from_slice(&level.gx.data[row + px..row + px + ps]);
            jy.extend_from_slice(&level.gy.data[row + px..row + px + ps]);
        }
        // Mean normalisation makes the patch SSD blind to a local brightness offset; its
        // Jacobian is then the gradient minus its mean.
        for v in [&mut t, &mut jx, &mut jy] {
            let mean = v.iter().sum::<f32>() / n as f32;
            v.iter_mut().for_each(|a| *a -= mean);
        }
        let (mut hxx, mut hxy, mut hyy) = (0.0f32, 0.0f32, 0.0f32);
        for (a, b) in jx.iter().zip(&jy) {
            hxx += a * a;
            hxy += a * b;
            hyy += b * b;
        }
        let det = hxx * hyy - hxy * hxy;
        // A textureless or purely one-directional patch gives no 2-D displacement.
        if !(det > 1e-3 * (hxx + hyy).powi(2)) || !(det > 1e-6) {
            return None;
        }
        Some(Self {
            t,
            jx,
            jy,
            h_inv: [hyy / det, -hxy / det, hxx / det],
        })
    }
}

/// Scratch buffer of one warped patch.
struct Warp {
    v: Vec<f32>,
}

/// `out[i]` interpolated between `r0[i..i + 2]` and `r1[i..i + 2]` with weights `w`. A function
/// of its own so that the compiler knows `out` does not overlap the rows and vectorises.
#[inline]
pub(super) fn bilinear_row(out: &mut [f32], r0: &[f32], r1: &[f32], w: [f32; 4]) {
    let n = out.len();
    let (a0, a1, b0, b1) = (&r0[..n], &r0[1..=n], &r1[..n], &r1[1..=n]);
    for i in 0..n {
        out[i] = w[0] * a0[i] + w[1] * a1[i] + w[2] * b0[i] + w[3] * b1[i];
    }
}

/// SSD of the mean-normalised residual and its Gauss–Newton gradient.
struct Residual {
    ssd: f32,
    bx: f32,
    by: f32,
}

impl Warp {
    /// The residual of the patch moved by `u`. All pixels share one set of bilinear weights
    /// because the patch moves by a single translation.
    ///
    /// With e = I1(x + u) − T (T has zero mean) and m = mean(e), the normalised residual is
    /// e − m, so SSD = Σe² − n·m², and since the centred Jacobian sums to zero,
    /// b = Σ J (e − m) = Σ J e: one pass, no stored residual.
    fn residual(&mut self, p: &Patch<'_>, u: [f32; 2]) -> Residual {
        // The presets' patch sizes get their own copies: with the size known at compile time
        // the row loops unroll (callgrind, a 640×480 `medium` pair: 8 % fewer instructions in
        // all, 109 M → 80 M in this function).
        match p.ps {
            8 => self.residual_sized::<8>(p, u),
            12 => self.residual_sized::<12>(p, u),
            _ => self.residual_sized::<0>(p, u),
        }
    }

    /// [`Self::residual`] for patches of `PS` pixels, or of `p.ps` pixels if `PS` is 0.
    fn residual_sized<const PS: usize>(&mut self, p: &Patch<'_>, u: [f32; 2]) -> Residual {
        let (level, tpl) = (p.level, p.tpl);
        let ps = if PS == 0 { p.ps } else { PS };
        let wp = level.i1.w;
        let Placement {
            x0,
            y0,
            w: [w00, w10, w01, w11],
        } = Placement::new(level.i1, level.border, ps, (p.px, p.py), u);
        for j in 0..ps {
            let r0 = &level.i1.data[(y0 + j) * wp + x0..(y0 + j) * wp + x0 + ps + 1];
            let r1 = &level.i1.data[(y0 + j + 1) * wp + x0..(y0 + j + 1) * wp + x0 + ps + 1];
            bilinear_row(
                &mut self.v[j * ps..(j + 1) * ps],
                r0,
                r1,
                [w00, w10, w01, w11],
            );
        }
        // Eight independent accumulators so the reductions vectorise.
        const L: usize = 8;
        let (mut se, mut see, mut sx, mut sy) =
            ([0.0f32; L], [0.0f32; L], [0.0f32; L], [0.0f32; L]);
        let n = ps * ps;
        let (v, t) = (self.v.chunks_exact(L), tpl.t.chunks_exact(L));
        let (jx, jy) = (tpl.jx.chunks_exact(L), tpl.jy.chunks_exact(L));
        let (v_rest, t_rest) = (v.remainder(), t.remainder());
        let (jx_rest, jy_rest) = (jx.remainder(), jy.remainder());
        for (((v, t), jx), jy) in v.zip(t).zip(jx).zip(jy) {
            for k in 0..L {
                let e = v[k] - t[k];
                se[k] += e;
                see[k] += e * e;
                sx[k] += jx[k] * e;
                sy[k] += jy[k] * e;
            }
        }
        for (((v, t), jx), jy) in v_rest.iter().zip(t_rest).zip(jx_rest).zip(jy_rest) {
            let e = v - t;
            se[0] += e;
            see[0] += e * e;
            sx[0] += jx * e;
            sy[0] += jy * e;
        }
        let sum = |a: [f32; L]| a.iter().sum::<f32>();
        let mean = sum(se) / n as f32;
        Residual {
            ssd: sum(see) - n as f32 * mean * mean,
            bx: sum(sx),
            by: sum(sy),
        }
    }

    /// `iterations` Gauss–Newton steps from `u`, whose residual is `r`; returns the
    /// lowest-SSD displacement seen and its SSD.
    fn descend(
        &mut self,
        p: &Patch<'_>,
        mut u: [f32; 2],
        mut r: Residual,
        iterations: usize,
    ) -> ([f32; 2], f32) {
        let mut best = (u, f32::INFINITY);
        for i in 0..iterations {
            if i > 0 {
                r = self.residual(p, u);
            }
            if r.ssd < best.1 {
                best = (u, r.ssd);
            }
            let [a, b, c] = p.tpl.h_inv;
            let (dx, dy) = (a * r.bx + b * r.by, b * r.bx + c * r.by);
            // Inverse compositional: the template's step is undone on the warp.
            u = [u[0] - dx, u[1] - dy];
            if dx * dx + dy * dy < 1e-3 {
                break;
            }
        }
        let ssd = self.residual(p, u).ssd;
        if ssd < best.1 {
            best = (u, ssd);
        }
        best
    }
}

/// Runs the inverse search for every patch; `init` is the dense flow at this level to start
/// from.
pub(crate) fn inverse_search(
    level: &SearchLevel<'_>,
    init: &[[f32; 2]],
    ps: usize,
    stride: usize,
    iterations: usize,
) -> PatchFlow {
    let (w, h) = (level.i0.w, level.i0.h);
    let xs = positions(w, ps, stride);
    let ys = positions(h, ps, stride);
    let nx = xs.len();
    let mut flow = vec![[0.0f32; 2]; nx * ys.len()];
    let first = iterations.div_ceil(2);
    let second = iterations - first;
    flow.par_chunks_mut(nx.max(1))
        .zip(ys.par_iter())
        .for_each(|(row, &py)| {
            let mut warp = Warp {
                v: vec![0.0; ps * ps],
            };
            let templates: Vec<Option<Template>> = xs
                .iter()
                .map(|&px| Template::new(level, px, py, ps))
                .collect();
            let start: Vec<[f32; 2]> = xs
                .iter()
                .map(|&px| init[(py + ps / 2) * w + px + ps / 2])
                .collect();
            let patch = |c: usize| {
                templates[c].as_ref().map(|tpl| Patch {
                    level,
                    tpl,
                    px: xs[c],
                    py,
                    ps,
                })
            };
            // Forward pass: start from the coarser flow or the left neighbour, whichever fits.
            let mut cost = vec![f32::INFINITY; nx];
            for c in 0..nx {
                let Some(patch) = patch(c) else {
                    row[c] = start[c];
                    continue;
                };
                let mut u = start[c];
                let mut r = warp.residual(&patch, u);
                if c > 0 {
                    let left = warp.residual(&patch, row[c - 1]);
                    if left.ssd < r.ssd {
                        (u, r) = (row[c - 1], left);
                    }
                }
                (row[c], cost[c]) = warp.descend(&patch, u, r, first);
            }
            // Backward pass: the right neighbour's result is the other candidate.
            for c in (0..nx).rev() {
                let Some(patch) = patch(c) else {
                    continue;
                };
                let mut u = row[c];
                if second > 0 {
                    let mut r = None;
                    if c + 1 < nx {
                        let right = warp.residual(&patch, row[c + 1]);
                        if right.ssd < cost[c] {
                            (u, r) = (row[c + 1], Some(right));
                        }
                    }
                    let r = r.unwrap_or_else(|| warp.residual(&patch, u));
                    (u, _) = warp.descend(&patch, u, r, second);
                }
                // A patch that wandered farther than its own size has lost its match.
                let d = [u[0] - start[c][0], u[1] - start[c][1]];
                row[c] = if d[0] * d[0] + d[1] * d[1] > (ps * ps) as f32 {
                    start[c]
                } else {
                    u
                };
            }
        });
    PatchFlow {
        size: ps,
        xs,
        ys,
        flow,
    }
}
