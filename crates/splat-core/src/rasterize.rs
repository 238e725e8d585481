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
use crate::fastmath::{exp_nonpositive, fma};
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
    // power = −½(a dx² + c dy²) − b dx dy, as dx·(−½a·dx − b·dy) − ½c·dy² so the dy terms are
    // per-row constants and the rest is two fused multiply-adds.
    let power = fma(dx, fma(-0.5 * s.a, dx, -s.b * dy), -0.5 * s.c * dy * dy);
    let g = exp_nonpositive(power);
    let alpha = (s.opacity * g).min(ALPHA_MAX);
    (g, alpha, power <= 0.0 && alpha >= min_alpha)
}

/// The image-x coordinates of a tile row's 16 pixels.
#[inline(always)]
pub(crate) fn row_xs(x0: i32) -> Row {
    std::array::from_fn(|l| (x0 + l as i32) as f32)
}

/// Pixels per SIMD group: a tile row is two groups of 8 (one AVX2 register each), and a splat
/// is evaluated only on the groups its footprint touches.
pub(crate) const LANES: usize = 8;

/// The 8 entries of a tile row starting at column `c0` (a multiple of 8). Slicing once, up
/// front, leaves the lane loops free of bounds checks, which is what lets them vectorise.
#[inline(always)]
pub(crate) fn group<T>(row: &[T; TILE], c0: usize) -> &[T; LANES] {
    row[c0..c0 + LANES]
        .try_into()
        .expect("lane group inside the row")
}

/// Mutable form of [`group`].
#[inline(always)]
pub(crate) fn group_mut<T>(row: &mut [T; TILE], c0: usize) -> &mut [T; LANES] {
    (&mut row[c0..c0 + LANES])
        .try_into()
        .expect("lane group inside the row")
}

/// Lane groups of a tile row (`ox..ox + 16`) that a footprint covers: 0, 1 or both.
#[inline(always)]
pub(crate) fn footprint_groups(f: &Footprint, ox: i32) -> std::ops::Range<usize> {
    let c0 = (f.x0 - ox).max(0) as usize;
    let c1 = (f.x1 - ox).min(TILE as i32 - 1);
    if c1 < 0 || c0 >= TILE {
        return 0..0;
    }
    c0 / LANES..c1 as usize / LANES + 1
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
    /// 1 while still blending (inside the region and mask, T not exhausted), else 0. A u32
    /// rather than a bool so the row loop needs no byte widening.
    pub alive: [[u32; TILE]; TILE],
    /// 1 + index (in the tile's list) of the last splat blended, 0 if none.
    pub last: [[u32; TILE]; TILE],
    /// Alive pixels per 8-lane group of each row, so dead groups are skipped.
    pub group_alive: [[u32; TILE / LANES]; TILE],
    pub n_alive: u32,
}

impl TileState {
    /// `alive(col, row)` says which pixels take part.
    pub fn new(alive: impl Fn(usize, usize) -> bool) -> Self {
        let alive: [[u32; TILE]; TILE] =
            std::array::from_fn(|r| std::array::from_fn(|c| u32::from(alive(c, r))));
        let n_alive = alive.iter().flatten().sum();
        let group_alive =
            alive.map(|row| std::array::from_fn(|g| row[g * LANES..(g + 1) * LANES].iter().sum()));
        Self {
            t: [[1.0; TILE]; TILE],
            color: [[[0.0; TILE]; TILE]; 3],
            depth: [[0.0; TILE]; TILE],
            alive,
            last: [[0; TILE]; TILE],
            group_alive,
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
        let fp = &footprints[id as usize];
        let groups = footprint_groups(fp, ox);
        for r in footprint_rows(fp, oy) {
            let dy = (oy + r as i32) as f32 - s.my;
            for g in groups.clone() {
                if state.group_alive[r][g] == 0 {
                    continue;
                }
                let mut weights = [0.0f32; LANES];
                let c0 = g * LANES;
                let (evaluated, finished) = blend_group(
                    s,
                    &xs,
                    dy,
                    min_alpha,
                    i as u32 + 1,
                    state,
                    r,
                    c0,
                    &mut weights,
                );
                fragments += u64::from(evaluated);
                state.n_alive -= finished;
                state.group_alive[r][g] -= finished;
                if let Some(top) = top_k.as_mut() {
                    for (c, &w) in weights.iter().enumerate() {
                        if w > 0.0 {
                            top.insert(r * TILE + c0 + c, id, w);
                        }
                    }
                }
            }
        }
    }
    fragments
}

/// One splat over 8 pixels of a tile row starting at column `c0`; returns (pixels evaluated,
/// pixels that stopped).
#[inline(always)]
fn blend_group(
    s: &Splat,
    xs: &Row,
    dy: f32,
    min_alpha: f32,
    index: u32,
    st: &mut TileState,
    r: usize,
    c0: usize,
    weights: &mut [f32; LANES],
) -> (u32, u32) {
    let (t, alive, last, depth) = (
        group_mut(&mut st.t[r], c0),
        group_mut(&mut st.alive[r], c0),
        group_mut(&mut st.last[r], c0),
        group_mut(&mut st.depth[r], c0),
    );
    let [cr, cg, cb] = &mut st.color;
    let (cr, cg, cb) = (
        group_mut(&mut cr[r], c0),
        group_mut(&mut cg[r], c0),
        group_mut(&mut cb[r], c0),
    );
    let xs = group(xs, c0);
    let mut evaluated = 0u32;
    let mut finished = 0u32;
    for l in 0..LANES {
        let (_, alpha, blendable) = alpha_at(s, xs[l] - s.mx, dy, min_alpha);
        let live = alive[l] != 0;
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
        alive[l] = u32::from(live && !finish);
        evaluated += u32::from(live);
        finished += u32::from(finish);
        weights[l] = w;
    }
    (evaluated, finished)
}
