// After the sort, one invocation per sorted intersection: the sort carried each key's
// position in emission order (`order`, tile_keys.wgsl); `ids` gets the Gaussian that emitted
// it, which the blend kernels read, and `sorted_at` the inverse permutation, with which
// reduce_grads.wgsl visits each Gaussian's tiles in emission order.
// Prepended: dispatch.wgsl.

struct Params {
    // intersections, unused ×3
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> order: array<u32>;
@group(0) @binding(2) var<storage, read> owner: array<u32>;
@group(0) @binding(3) var<storage, read_write> ids: array<u32>;
@group(0) @binding(4) var<storage, read_write> sorted_at: array<u32>;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let s = linear_workgroup(wid, nwg) * 64u + lid;
    if (s >= params.n.x) {
        return;
    }
    let u = order[s];
    ids[s] = owner[u];
    sorted_at[u] = s;
}
