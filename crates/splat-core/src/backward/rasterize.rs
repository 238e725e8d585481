//! Backward of [`crate::rasterize`]: per tile, splats back to front, recovering the
//! transmittance T_i = T_{i+1} / (1 − α_i) from the final T the forward pass kept.
//!
//! For pixel colour C = Σ c_i α_i T_i + T_N·bg, with B_i = Σ_{j>i} c_j α_j T_j:
//! ∂C/∂α_i = c_i T_i − (B_i + T_N·bg)/(1 − α_i); the same form holds for depth (eq. 2, no
//! background) and accumulated alpha A = 1 − T_N gives ∂A/∂α_i = T_N/(1 − α_i).
//! α = o·exp(power) unless clamped at 0.99, where it no longer depends on the splat.
//!
//! Each splat's gradient sums over the tile's pixels go to the splat's own slot of the sorted
//! intersection list, so no two threads write the same memory and the later per-Gaussian sum
//! runs in a fixed order: results are bitwise identical for any thread count.

use crate::bin::TILE;
use crate::project::{Footprint, Splat};
use crate::rasterize::{
    ALPHA_MAX, LANES, Row, alpha_at, footprint_groups, footprint_rows, group, group_mut, row_xs,
};

/// Gradient of the loss with respect to one splat's screen-space parameters, in this order:
/// centre x, centre y, conic a, b, c, opacity, colour r, g, b, depth.
pub(crate) type SplatGrad = [f32; 10];

/// Per-pixel inputs of a tile's backward pass.
pub(crate) struct TileGradInput {
    /// dL/d colour, per channel.
    pub v_color: [[Row; TILE]; 3],
    /// dL/d depth (eq. 2).
    pub v_depth: [Row; TILE],
    /// dL/d accumulated alpha.
    pub v_alpha: [Row; TILE],
    /// Final transmittance T_N of the forward pass.
    pub t_final: [Row; TILE],
    /// 1 + index of the last splat blended, per pixel (0 = none).
    pub last: [[u32; TILE]; TILE],
}

/// Running back-to-front state of a tile.
struct BackState {
    t: [Row; TILE],
    behind_color: [[Row; TILE]; 3],
    behind_depth: [Row; TILE],
}

/// Lane-wise gradient sums of the splat being processed (reduced once per splat).
struct LaneSums([[f32; LANES]; 10]);

/// Fills `slots[i]` with the gradient of splat `ids[i]` over this tile.
pub(crate) fn backward_tile(
    input: &TileGradInput,
    (ox, oy): (i32, i32),
    ids: &[u32],
    splats: &[Splat],
    footprints: &[Footprint],
    background: [f32; 3],
    min_alpha: f32,
    slots: &mut [SplatGrad],
) {
    let n = input.last.iter().flatten().copied().max().unwrap_or(0) as usize;
    let xs = row_xs(ox);
    let mut st = BackState {
        t: input.t_final,
        behind_color: [[[0.0; TILE]; TILE]; 3],
        behind_depth: [[0.0; TILE]; TILE],
    };
    slots[n..].fill([0.0; 10]);
    for i in (0..n).rev() {
        let id = ids[i] as usize;
        let s = &splats[id];
        let mut sums = LaneSums([[0.0; LANES]; 10]);
        let fp = &footprints[id];
        let groups = footprint_groups(fp, ox);
        for r in footprint_rows(fp, oy) {
            let dy = (oy + r as i32) as f32 - s.my;
            for g in groups.clone() {
                let at = (r, g * LANES);
                backward_group(
                    s, &xs, dy, min_alpha, i as u32, input, &mut st, at, background, &mut sums,
                );
            }
        }
        slots[i] = sums.0.map(|lanes| lanes.iter().sum());
    }
}

/// One splat over the 8 pixels of tile row `at.0` starting at column `at.1`.
#[inline(always)]
fn backward_group(
    s: &Splat,
    xs: &Row,
    dy: f32,
    min_alpha: f32,
    index: u32,
    input: &TileGradInput,
    st: &mut BackState,
    (r, c0): (usize, usize),
    bg: [f32; 3],
    sums: &mut LaneSums,
) {
    let [vr, vg, vb] = [
        group(&input.v_color[0][r], c0),
        group(&input.v_color[1][r], c0),
        group(&input.v_color[2][r], c0),
    ];
    let (vd, va, tn, last) = (
        group(&input.v_depth[r], c0),
        group(&input.v_alpha[r], c0),
        group(&input.t_final[r], c0),
        group(&input.last[r], c0),
    );
    let t = group_mut(&mut st.t[r], c0);
    let [br, bgc, bb] = &mut st.behind_color;
    let (br, bgc, bb) = (
        group_mut(&mut br[r], c0),
        group_mut(&mut bgc[r], c0),
        group_mut(&mut bb[r], c0),
    );
    let bd = group_mut(&mut st.behind_depth[r], c0);
    let xs = group(xs, c0);
    let [s_mx, s_my, s_a, s_b, s_c, s_o, s_r, s_g, s_bl, s_d] = &mut sums.0;
    let [cr, cg, cb] = s.color;
    for l in 0..LANES {
        let dx = xs[l] - s.mx;
        let (g, alpha, blendable) = alpha_at(s, dx, dy, min_alpha);
        let ok = blendable && index < last[l];
        let inv = 1.0 / (1.0 - alpha);
        let t_i = t[l] * inv;
        let w = alpha * t_i;
        let v_alpha = vr[l] * (cr * t_i - (br[l] + tn[l] * bg[0]) * inv)
            + vg[l] * (cg * t_i - (bgc[l] + tn[l] * bg[1]) * inv)
            + vb[l] * (cb * t_i - (bb[l] + tn[l] * bg[2]) * inv)
            + vd[l] * (s.depth * t_i - bd[l] * inv)
            + va[l] * tn[l] * inv;
        // A clamped α is constant in the splat's parameters.
        let live = ok && s.opacity * g < ALPHA_MAX;
        let v_power = if live { alpha * v_alpha } else { 0.0 };
        let w_ok = if ok { w } else { 0.0 };
        s_mx[l] += v_power * (s.a * dx + s.b * dy);
        s_my[l] += v_power * (s.c * dy + s.b * dx);
        s_a[l] += v_power * (-0.5 * dx * dx);
        s_b[l] += v_power * (-dx * dy);
        s_c[l] += v_power * (-0.5 * dy * dy);
        s_o[l] += if live { g * v_alpha } else { 0.0 };
        s_r[l] += vr[l] * w_ok;
        s_g[l] += vg[l] * w_ok;
        s_bl[l] += vb[l] * w_ok;
        s_d[l] += vd[l] * w_ok;
        t[l] = if ok { t_i } else { t[l] };
        br[l] += cr * w_ok;
        bgc[l] += cg * w_ok;
        bb[l] += cb * w_ok;
        bd[l] += s.depth * w_ok;
    }
}
