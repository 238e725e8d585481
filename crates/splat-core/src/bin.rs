//! Tile binning: which splats touch which 16×16 tile, in front-to-back order per tile.
//!
//! Each (Gaussian, tile) intersection gets the key `depth_bits << 32 | gaussian_id`; a stable
//! counting sort by tile followed by a per-tile sort of the keys gives a depth order that is
//! unique (ties broken by id) and so independent of the thread count.

use rayon::prelude::*;

use crate::PixelRect;
use crate::project::Footprint;

/// Tile edge in pixels.
pub(crate) const TILE: usize = 16;
/// Gaussians per parallel work item in per-Gaussian loops.
pub(crate) const GAUSSIAN_BLOCK: usize = 4096;

/// The tile grid over the rendered region.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TileGrid {
    pub region: PixelRect,
    pub tiles_x: usize,
    pub tiles_y: usize,
}

impl TileGrid {
    pub fn new(region: PixelRect) -> Self {
        Self {
            region,
            tiles_x: (region.width as usize).div_ceil(TILE),
            tiles_y: (region.height as usize).div_ceil(TILE),
        }
    }

    pub fn len(&self) -> usize {
        self.tiles_x * self.tiles_y
    }

    /// Image coordinates of tile `t`'s top-left pixel.
    pub fn origin(&self, t: usize) -> (i32, i32) {
        let (tx, ty) = (t % self.tiles_x, t / self.tiles_x);
        (
            (self.region.x as usize + tx * TILE) as i32,
            (self.region.y as usize + ty * TILE) as i32,
        )
    }

    /// Indices of the tiles a footprint (clipped to the region) covers, row by row.
    pub fn tiles_of(&self, f: &Footprint) -> impl Iterator<Item = usize> + use<> {
        let (ox, oy) = (self.region.x as i32, self.region.y as i32);
        let tiles_x = self.tiles_x;
        let (tx0, ty0, tx1, ty1) = if f.is_empty() {
            (1, 1, 0, 0)
        } else {
            (
                (f.x0 - ox) as usize / TILE,
                (f.y0 - oy) as usize / TILE,
                (f.x1 - ox) as usize / TILE,
                (f.y1 - oy) as usize / TILE,
            )
        };
        (ty0..=ty1).flat_map(move |ty| (tx0..=tx1).map(move |tx| ty * tiles_x + tx))
    }
}

/// Sorted intersections: tile `t` owns `ids[ranges[t].0..ranges[t].1]`, front to back.
#[derive(Clone, Debug, Default)]
pub(crate) struct Bins {
    pub ranges: Vec<(usize, usize)>,
    pub ids: Vec<u32>,
}

/// Splits `data` into consecutive pieces of the given lengths.
pub(crate) fn split_lengths<T>(
    mut data: &mut [T],
    lengths: impl Iterator<Item = usize>,
) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for len in lengths {
        let (head, tail) = data.split_at_mut(len);
        out.push(head);
        data = tail;
    }
    out
}

/// Bins footprints into tiles; `active` (one flag per tile) skips tiles nothing is drawn in.
pub(crate) fn bin(
    grid: &TileGrid,
    footprints: &[Footprint],
    depths: &[f32],
    active: Option<&[bool]>,
) -> Bins {
    let n_tiles = grid.len();
    let tiles_of = |f: &Footprint| grid.tiles_of(f).filter(|&t| active.is_none_or(|a| a[t]));

    // Per block of Gaussians, its intersections grouped by tile (a stable counting sort), with
    // the block's start offset of every tile.
    let blocks: Vec<(Vec<u64>, Vec<u32>)> = footprints
        .par_chunks(GAUSSIAN_BLOCK)
        .enumerate()
        .map(|(b, fps)| {
            let first = b * GAUSSIAN_BLOCK;
            let mut offsets = vec![0u32; n_tiles + 1];
            for f in fps {
                for t in tiles_of(f) {
                    offsets[t + 1] += 1;
                }
            }
            for t in 0..n_tiles {
                offsets[t + 1] += offsets[t];
            }
            let mut fill = offsets.clone();
            let mut keys = vec![0u64; offsets[n_tiles] as usize];
            for (k, f) in fps.iter().enumerate() {
                let g = first + k;
                let key = (u64::from(depths[g].to_bits()) << 32) | g as u64;
                for t in tiles_of(f) {
                    keys[fill[t] as usize] = key;
                    fill[t] += 1;
                }
            }
            (keys, offsets)
        })
        .collect();

    // Tile t gathers its entries from every block, in block order, then sorts them by depth.
    let mut ranges = Vec::with_capacity(n_tiles);
    let mut start = 0;
    for t in 0..n_tiles {
        let n: usize = blocks.iter().map(|(_, o)| (o[t + 1] - o[t]) as usize).sum();
        ranges.push((start, start + n));
        start += n;
    }
    let mut sorted = vec![0u64; start];
    split_lengths(&mut sorted, ranges.iter().map(|r| r.1 - r.0))
        .into_par_iter()
        .enumerate()
        .for_each(|(t, seg)| {
            let mut k = 0;
            for (keys, o) in &blocks {
                let part = &keys[o[t] as usize..o[t + 1] as usize];
                seg[k..k + part.len()].copy_from_slice(part);
                k += part.len();
            }
            seg.sort_unstable();
        });
    let ids = sorted.par_iter().map(|&k| k as u32).collect();
    Bins { ranges, ids }
}
