//! Tile binning on the device: tiles per footprint, their prefix sum, (tile, depth) keys,
//! a stable radix sort and per-tile ranges — the GPU form of splat-core's bin.rs, giving the
//! same front-to-back order per tile (ties by Gaussian index).

use crate::bytes::from_u32;
use crate::pool::{STORAGE, UNIFORM};
use crate::project::WORKGROUP;
use crate::{Error, GpuRasterizer};

/// Entries per prefix-sum workgroup and per radix-sort block (the shaders' `BLOCK`).
const BLOCK: u32 = 256;
/// Digit values per radix pass (8 bits).
const RADIX: u32 = 256;
/// Parameter blocks per prefix sum, one per level (256⁸ entries is beyond any buffer).
const SCAN_LEVELS: u32 = 8;

/// The sorted intersections: Gaussian index per entry, each tile's [start, end), and where
/// each intersection, in emission order (Gaussian by Gaussian), was sorted to.
pub(crate) struct Bins {
    pub values: wgpu::Buffer,
    pub ranges: wgpu::Buffer,
    pub sorted_at: wgpu::Buffer,
}

/// The (bit shift, word) of each radix pass: four over the depth bits, then enough over the
/// tile index to cover `n_tiles`.
fn radix_passes(n_tiles: u32) -> Vec<(u32, u32)> {
    let tile_bits = 32 - n_tiles.saturating_sub(1).leading_zeros();
    let depth = (0..4).map(|p| (8 * p, 0));
    let tile = (0..tile_bits.div_ceil(8)).map(|p| (8 * p, 1));
    depth.chain(tile).collect()
}

impl GpuRasterizer {
    /// Records the exclusive prefix sum of `data[..n]` in place; `slot` keeps the parameter
    /// blocks of scans recorded into one submission apart.
    pub(crate) fn encode_scan(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        data: &wgpu::Buffer,
        n: u32,
        slot: u32,
        level: u32,
    ) -> Result<(), Error> {
        let blocks = n.div_ceil(BLOCK);
        let key = slot * SCAN_LEVELS + level;
        let sums = self.buffer(("scan_sums", key), 4 * u64::from(blocks), STORAGE)?;
        let params = self.upload(("scan_params", key), &from_u32(&[n, blocks, 0, 0]), UNIFORM)?;
        let grid = self.gpu.grid(blocks);
        let bindings = [(0, &params), (1, data), (2, &sums)];
        self.gpu
            .pass(enc, &self.gpu.kernels.scan_blocks, &bindings, grid);
        if blocks > 1 {
            self.encode_scan(enc, &sums, blocks, slot, level + 1)?;
            self.gpu
                .pass(enc, &self.gpu.kernels.scan_add, &bindings, grid);
        }
        Ok(())
    }

    /// Records the per-Gaussian tile counts (an `n + 1`-entry buffer, exclusive-scanned so
    /// entry `i` is Gaussian `i`'s first key and entry `n` the total) and the visible count.
    pub(crate) fn encode_counts(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        (grid, active): (&wgpu::Buffer, &wgpu::Buffer),
        splats: &wgpu::Buffer,
        n: u32,
    ) -> Result<(wgpu::Buffer, wgpu::Buffer), Error> {
        let counts = self.buffer(("counts", 0), 4 * (u64::from(n) + 1), STORAGE)?;
        let stats = self.buffer(("stats", 0), 16, STORAGE)?;
        enc.clear_buffer(&stats, 0, None);
        self.gpu.pass(
            enc,
            &self.gpu.kernels.tile_count,
            &[
                (0, grid),
                (1, splats),
                (2, &counts),
                (6, &stats),
                (7, active),
            ],
            self.gpu.grid((n + 1).div_ceil(WORKGROUP)),
        );
        self.encode_scan(enc, &counts, n + 1, 0, 0)?;
        Ok((counts, stats))
    }

    /// Records key emission, the radix sort of `total` keys and the tile ranges.
    pub(crate) fn encode_bins(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        (grid, active): (&wgpu::Buffer, &wgpu::Buffer),
        splats: &wgpu::Buffer,
        offsets: &wgpu::Buffer,
        (n, total, n_tiles): (u32, u32, u32),
    ) -> Result<Bins, Error> {
        let bytes = 4 * u64::from(total);
        let mut sets = Vec::with_capacity(2);
        for set in 0..2 {
            sets.push([
                self.buffer(("keys_tile", set), bytes, STORAGE)?,
                self.buffer(("keys_depth", set), bytes, STORAGE)?,
                self.buffer(("values", set), bytes, STORAGE)?,
            ]);
        }
        let ranges = self.buffer(("ranges", 0), 8 * u64::from(n_tiles), STORAGE)?;
        enc.clear_buffer(&ranges, 0, None);
        let ids = self.buffer(("ids", 0), bytes, STORAGE)?;
        let sorted_at = self.buffer(("sorted_at", 0), bytes, STORAGE)?;
        if total == 0 {
            return Ok(Bins {
                values: ids,
                ranges,
                sorted_at,
            });
        }
        let owner = self.buffer(("owner", 0), bytes, STORAGE)?;
        let [tile, depth, value] = &sets[0];
        self.gpu.pass(
            enc,
            &self.gpu.kernels.tile_emit,
            &[
                (0, grid),
                (1, splats),
                (2, offsets),
                (3, tile),
                (4, depth),
                (5, value),
                (7, active),
                (8, &owner),
            ],
            self.gpu.grid(n.div_ceil(WORKGROUP)),
        );

        let blocks = total.div_ceil(BLOCK);
        let hist = self.buffer(
            ("radix_hist", 0),
            4 * u64::from(RADIX) * u64::from(blocks),
            STORAGE,
        )?;
        let mut cur = 0;
        for (p, (shift, word)) in radix_passes(n_tiles).into_iter().enumerate() {
            let p = p as u32;
            let params = self.upload(
                ("radix_params", p),
                &from_u32(&[total, blocks, shift, word]),
                UNIFORM,
            )?;
            let ([t_in, d_in, v_in], [t_out, d_out, v_out]) = (&sets[cur], &sets[1 - cur]);
            let grid = self.gpu.grid(blocks.div_ceil(WORKGROUP));
            self.gpu.pass(
                enc,
                &self.gpu.kernels.radix_histogram,
                &[(0, &params), (1, t_in), (2, d_in), (4, &hist)],
                grid,
            );
            self.encode_scan(enc, &hist, RADIX * blocks, 1 + p, 0)?;
            self.gpu.pass(
                enc,
                &self.gpu.kernels.radix_scatter,
                &[
                    (0, &params),
                    (1, t_in),
                    (2, d_in),
                    (3, v_in),
                    (4, &hist),
                    (5, t_out),
                    (6, d_out),
                    (7, v_out),
                ],
                grid,
            );
            cur = 1 - cur;
        }
        let [tile, _, order] = &sets[cur];
        let params = self.upload(("ranges_params", 0), &from_u32(&[total, 0, 0, 0]), UNIFORM)?;
        let grid = self.gpu.grid(total.div_ceil(WORKGROUP));
        self.gpu.pass(
            enc,
            &self.gpu.kernels.tile_ranges,
            &[(0, &params), (1, tile), (2, &ranges)],
            grid,
        );
        self.gpu.pass(
            enc,
            &self.gpu.kernels.tile_ids,
            &[
                (0, &params),
                (1, order),
                (2, &owner),
                (3, &ids),
                (4, &sorted_at),
            ],
            grid,
        );
        Ok(Bins {
            values: ids,
            ranges,
            sorted_at,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::radix_passes;

    #[test]
    fn radix_passes_cover_the_depth_word_and_the_tile_bits() {
        assert_eq!(radix_passes(1).len(), 4);
        assert_eq!(radix_passes(256).len(), 5);
        assert_eq!(radix_passes(257).len(), 6);
        // 640×480 has 40×30 tiles: 11 bits.
        assert_eq!(
            radix_passes(1200),
            vec![(0, 0), (8, 0), (16, 0), (24, 0), (0, 1), (8, 1)]
        );
    }
}
