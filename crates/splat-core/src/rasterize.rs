//! Forward rasterisation of one 16×16 tile: front-to-back α-blending (eq. 2).
//!
//! Threads map to tiles; inside a tile the loop runs splat by splat, and for each splat over the
//! rows of its footprint, 16 pixels (one row) at a time. The row loop is branch-free so it
//! compiles to SIMD; per-pixel state (transmittance T, colour, depth) lives in the tile's
//! arrays, and the splat's parameters stay in registers.
//!
//! Per pixel: α = min(0.99, o·exp(power)); a splat is skipped where α < α_min (1/255 by
//! default) or power > 0;
//! a pixel stops (3DGS's rule) at the first splat that would push T below 10⁻⁴, which is then
//! not blended.

use crate::bin::TILE;
use crate::fastmath::exp_nonpositive;
use crate::project::{Footprint, Splat};

/// Largest α of one splat at one pixel.
pub(crate) const ALPHA_MAX: f32 = 0.99;
/// Transmittance below which a pixel stops blending.
pub(crate) const T_MIN: f32 = 1e-4;
/// Pixels per tile.
pub(crate) const TILE_PIXELS: usize = TILE * TILE;

/// One row of a tile, one value per pixel.
pub(crate) type Row = [f32; TILE];

/// Gaussian falloff `g = exp(power)`, `α = min(0.99, o·g)`, and whether the splat is blended at
/// offset `(dx, dy)` = pixel − centre. Forward and backward share it so their decisions agree.
#[inline(always)]
pub(crate) fn alpha_at(s: &Splat, dx: f32, dy: f32, min_alpha: f32) -> (f32, f32, bool) {
    let power = -0.5 * (s.a * dx * dx + s.c * dy * dy) - s.b * dx * dy;
    let g = exp_nonpositive(power);
    let alpha = (s.opacity * g).min(ALPHA_MAX);
    (g, alpha, power <= 0.0 && alpha >= min_alpha)
}

/// The image-x coordinates of a tile row's 16 pixels.
#[inline(always)]
pub(crate) fn row_xs(x0: i32) -> Row {
    std::array::from_fn(|l| (x0 + l as i32) as f32)
}

/// Rows of tile (`oy..oy + 16`) that a footprint covers, as tile-local indices.
#[inline(always)]
pub(crate) fn footprint_rows(f: &Footprint, oy: i32) -> std::ops::Range<usize> {
    let r0 = (f.y0 - oy).max(0) as usize;
    let r1 = ((f.y1 - oy + 1).max(0) as usize).min(TILE);
    r0..r1.max(r0)
}

/// Per-pixel blend state of a tile.
pub(crate) struct TileState {
    pub t: [Row; TILE],
    pub color: [[Row; TILE]; 3],
    pub depth: [Row; TILE],
    /// Still blending (inside the region and mask, T not exhausted).
    pub alive: [[bool; TILE]; TILE],
    /// 1 + index (in the tile's list) of the last splat blended, 0 if none.
    pub last: [[u32; TILE]; TILE],
    pub n_alive: u32,
}

impl TileState {
    /// `alive(col, row)` says which pixels take part.
    pub fn new(alive: impl Fn(usize, usize) -> bool) -> Self {
        let alive: [[bool; TILE]; TILE] =
            std::array::from_fn(|r| std::array::from_fn(|c| alive(c, r)));
        let n_alive = alive.iter().flatten().filter(|a| **a).count() as u32;
        Self {
            t: [[1.0; TILE]; TILE],
            color: [[[0.0; TILE]; TILE]; 3],
            depth: [[0.0; TILE]; TILE],
            alive,
            last: [[0; TILE]; TILE],
            n_alive,
        }
    }
}

/// Top-K contributors of a tile's pixels: `k` slots per pixel, heaviest first.
pub(crate) struct TopK<'a> {
    pub k: usize,
    pub ids: &'a mut [u32],
    pub weights: &'a mut [f32],
}

impl TopK<'_> {
    fn insert(&mut self, pixel: usize, id: u32, w: f32) {
        let ids = &mut self.ids[pixel * self.k..(pixel + 1) * self.k];
        let ws = &mut self.weights[pixel * self.k..(pixel + 1) * self.k];
        let Some(pos) = ws.iter().position(|&x| w > x) else {
            return;
        };
        ids.copy_within(pos..self.k - 1, pos + 1);
        ws.copy_within(pos..self.k - 1, pos + 1);
        ids[pos] = id;
        ws[pos] = w;
    }
}

/// Blends splats `ids` (front to back) into the tile whose top-left pixel is `(ox, oy)`.
/// Returns the number of (pixel, splat) evaluations.
pub(crate) fn blend_tile(
    state: &mut TileState,
    (ox, oy): (i32, i32),
    ids: &[u32],
    splats: &[Splat],
    footprints: &[Footprint],
    min_alpha: f32,
    mut top_k: Option<TopK<'_>>,
) -> u64 {
    let xs = row_xs(ox);
    let mut fragments = 0u64;
    for (i, &id) in ids.iter().enumerate() {
        if state.n_alive == 0 {
            break;
        }
        let s = &splats[id as usize];
        for r in footprint_rows(&footprints[id as usize], oy) {
            let dy = (oy + r as i32) as f32 - s.my;
            let mut weights = [0.0f32; TILE];
            let (evaluated, finished) =
                blend_row(s, &xs, dy, min_alpha, i as u32 + 1, state, r, &mut weights);
            fragments += u64::from(evaluated);
            state.n_alive -= finished;
            if let Some(top) = top_k.as_mut() {
                for (c, &w) in weights.iter().enumerate() {
                    if w > 0.0 {
                        top.insert(r * TILE + c, id, w);
                    }
                }
            }
        }
    }
    fragments
}

/// One splat over one tile row; returns (pixels evaluated, pixels that stopped).
#[inline(always)]
fn blend_row(
    s: &Splat,
    xs: &Row,
    dy: f32,
    min_alpha: f32,
    index: u32,
    st: &mut TileState,
    r: usize,
    weights: &mut Row,
) -> (u32, u32) {
    let (t, alive, last, depth) = (
        &mut st.t[r],
        &mut st.alive[r],
        &mut st.last[r],
        &mut st.depth[r],
    );
    let [cr, cg, cb] = &mut st.color;
    let (cr, cg, cb) = (&mut cr[r], &mut cg[r], &mut cb[r]);
    let mut evaluated = 0u32;
    let mut finished = 0u32;
    for l in 0..TILE {
        let (_, alpha, blendable) = alpha_at(s, xs[l] - s.mx, dy, min_alpha);
        let live = alive[l];
        let ok = blendable && live;
        let next_t = t[l] * (1.0 - alpha);
        let finish = ok && next_t < T_MIN;
        let blend = ok && !finish;
        let w = if blend { alpha * t[l] } else { 0.0 };
        cr[l] += w * s.color[0];
        cg[l] += w * s.color[1];
        cb[l] += w * s.color[2];
        depth[l] += w * s.depth;
        t[l] = if blend { next_t } else { t[l] };
        last[l] = if blend { index } else { last[l] };
        alive[l] = live && !finish;
        evaluated += u32::from(live);
        finished += u32::from(finish);
        weights[l] = w;
    }
    (evaluated, finished)
}
