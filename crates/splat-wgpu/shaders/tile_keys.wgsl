// Tile binning, in two kernels over the Gaussians (one invocation each), around a prefix sum:
// `count` writes how many 16×16 tiles each footprint covers (plus a zero after the last, so the
// exclusive scan's final entry is the total), `emit` writes one (tile, depth) key per
// intersection at the scanned offset, with that offset as its value (the sort carries it, so
// that each sorted key can be traced back to its place in emission order, tile_ids.wgsl) and
// the Gaussian's index in `owner`. Keys are emitted Gaussian by Gaussian, so a stable sort
// leaves equal depths in index order, as splat-core does.
// Prepended: dispatch.wgsl, splat.wgsl.

struct Grid {
    // render region x, y, width, height
    region: vec4<u32>,
    // tiles in x, tiles in y, Gaussian count, 1 when `active_tiles` is used
    tiles: vec4<u32>,
}

@group(0) @binding(0) var<uniform> grid: Grid;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;
@group(0) @binding(2) var<storage, read_write> counts: array<u32>;
@group(0) @binding(3) var<storage, read_write> keys_tile: array<u32>;
@group(0) @binding(4) var<storage, read_write> keys_depth: array<u32>;
@group(0) @binding(5) var<storage, read_write> values: array<u32>;
// [0]: Gaussians with a non-empty footprint.
@group(0) @binding(6) var<storage, read_write> stats: array<atomic<u32>>;
// Per tile, nonzero where a render mask selects a pixel: other tiles get no keys (as on the
// CPU, where masked-out tiles cost nothing).
@group(0) @binding(7) var<storage, read> active_tiles: array<u32>;
// Per intersection in emission order, the Gaussian that emitted it.
@group(0) @binding(8) var<storage, read_write> owner: array<u32>;

fn tile_active(t: u32) -> bool {
    return grid.tiles.w == 0u || active_tiles[t] != 0u;
}

// Tile rectangle (inclusive) of a non-empty footprint.
fn tile_rect(f: vec4<i32>) -> vec4<u32> {
    let o = vec4<i32>(vec2<i32>(grid.region.xy), vec2<i32>(grid.region.xy));
    return vec4<u32>(f - o) / TILE;
}

@compute @workgroup_size(64)
fn count(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_workgroup(wid, nwg) * 64u + lid;
    let n = grid.tiles.z;
    if (i > n) {
        return;
    }
    if (i == n || footprint_empty(splats[i].footprint)) {
        counts[i] = 0u;
        return;
    }
    let r = tile_rect(splats[i].footprint);
    atomicAdd(&stats[0], 1u);
    if (grid.tiles.w == 0u) {
        counts[i] = (r.z - r.x + 1u) * (r.w - r.y + 1u);
        return;
    }
    var c = 0u;
    for (var ty = r.y; ty <= r.w; ty = ty + 1u) {
        for (var tx = r.x; tx <= r.z; tx = tx + 1u) {
            c = c + u32(tile_active(ty * grid.tiles.x + tx));
        }
    }
    counts[i] = c;
}

@compute @workgroup_size(64)
fn emit(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_workgroup(wid, nwg) * 64u + lid;
    if (i >= grid.tiles.z) {
        return;
    }
    let s = splats[i];
    if (footprint_empty(s.footprint)) {
        return;
    }
    let r = tile_rect(s.footprint);
    // Positive depths order like their IEEE bits.
    let depth = bitcast<u32>(s.centre.z);
    var o = counts[i];
    for (var ty = r.y; ty <= r.w; ty = ty + 1u) {
        for (var tx = r.x; tx <= r.z; tx = tx + 1u) {
            let t = ty * grid.tiles.x + tx;
            if (tile_active(t)) {
                keys_tile[o] = t;
                keys_depth[o] = depth;
                values[o] = o;
                owner[o] = i;
                o = o + 1u;
            }
        }
    }
}
