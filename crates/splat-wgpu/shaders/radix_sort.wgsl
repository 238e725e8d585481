// One pass of a stable least-significant-digit radix sort of (tile, depth) keys with their
// values, 8 bits per pass. Each invocation owns a block of 256 consecutive entries: `histogram`
// counts the block's digits into `hist[digit * blocks + block]`; the host scans `hist`
// (exclusive prefix sum, digit-major, so equal digits keep block order); `scatter` walks the
// block in order and moves each entry to its digit's next slot, so the pass is stable.
// Prepended: dispatch.wgsl.

struct Params {
    // entries, blocks, bit shift, word (0: depth, 1: tile)
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> tile_in: array<u32>;
@group(0) @binding(2) var<storage, read> depth_in: array<u32>;
@group(0) @binding(3) var<storage, read> value_in: array<u32>;
@group(0) @binding(4) var<storage, read_write> hist: array<u32>;
@group(0) @binding(5) var<storage, read_write> tile_out: array<u32>;
@group(0) @binding(6) var<storage, read_write> depth_out: array<u32>;
@group(0) @binding(7) var<storage, read_write> value_out: array<u32>;

const BLOCK: u32 = 256u;
const RADIX: u32 = 256u;

fn digit(k: u32) -> u32 {
    var key = depth_in[k];
    if (params.n.w == 1u) {
        key = tile_in[k];
    }
    return (key >> params.n.z) & (RADIX - 1u);
}

// The [start, end) of the keys block `block` owns.
fn block_keys(block: u32) -> vec2<u32> {
    return vec2<u32>(block * BLOCK, min(params.n.x, (block + 1u) * BLOCK));
}

@compute @workgroup_size(64)
fn histogram(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = linear_workgroup(wid, nwg) * 64u + lid;
    if (block >= params.n.y) {
        return;
    }
    let keys = block_keys(block);
    var counts: array<u32, 256>;
    for (var k = keys.x; k < keys.y; k = k + 1u) {
        let d = digit(k);
        counts[d] = counts[d] + 1u;
    }
    for (var d = 0u; d < RADIX; d = d + 1u) {
        hist[d * params.n.y + block] = counts[d];
    }
}

@compute @workgroup_size(64)
fn scatter(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = linear_workgroup(wid, nwg) * 64u + lid;
    if (block >= params.n.y) {
        return;
    }
    let keys = block_keys(block);
    var next: array<u32, 256>;
    for (var d = 0u; d < RADIX; d = d + 1u) {
        next[d] = hist[d * params.n.y + block];
    }
    for (var k = keys.x; k < keys.y; k = k + 1u) {
        let d = digit(k);
        let to = next[d];
        next[d] = to + 1u;
        tile_out[to] = tile_in[k];
        depth_out[to] = depth_in[k];
        value_out[to] = value_in[k];
    }
}
