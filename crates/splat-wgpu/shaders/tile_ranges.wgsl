// Per-tile ranges of the sorted intersections, one invocation per intersection: the first of
// a tile's run writes its start, the last its end. Tiles without intersections keep the
// [0, 0) the host cleared them to.
// Prepended: dispatch.wgsl.

struct Params {
    // intersections, unused ×3
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> keys_tile: array<u32>;
@group(0) @binding(2) var<storage, read_write> ranges: array<vec2<u32>>;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let k = linear_workgroup(wid, nwg) * 64u + lid;
    let n = params.n.x;
    if (k >= n) {
        return;
    }
    let tile = keys_tile[k];
    if (k == 0u || keys_tile[k - 1u] != tile) {
        ranges[tile].x = k;
    }
    if (k + 1u == n || keys_tile[k + 1u] != tile) {
        ranges[tile].y = k + 1u;
    }
}
