// One invocation per Gaussian: its ten screen-space gradients, the sum of its tiles' partial
// sums (rasterize_backward.wgsl, one per sorted intersection) taken in the order its keys were
// emitted. The order is fixed by the scene, not by the order the GPU ran the tiles in, so the
// gradients repeat bit for bit.
// Prepended: dispatch.wgsl.

const SLOTS: u32 = 10u;

struct Params {
    // Gaussians, unused ×3
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: Params;
// Exclusive prefix sum of the tiles per Gaussian (n + 1 entries): Gaussian i's keys are
// [offsets[i], offsets[i + 1]) in emission order.
@group(0) @binding(1) var<storage, read> offsets: array<u32>;
@group(0) @binding(2) var<storage, read> sorted_at: array<u32>;
@group(0) @binding(3) var<storage, read> partials: array<f32>;
@group(0) @binding(4) var<storage, read_write> splat_grads: array<f32>;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_workgroup(wid, nwg) * 64u + lid;
    if (i >= params.n.x) {
        return;
    }
    var acc: array<f32, 10>;
    for (var u = offsets[i]; u < offsets[i + 1u]; u = u + 1u) {
        let b = sorted_at[u] * SLOTS;
        for (var k = 0u; k < SLOTS; k = k + 1u) {
            acc[k] = acc[k] + partials[b + k];
        }
    }
    for (var k = 0u; k < SLOTS; k = k + 1u) {
        splat_grads[i * SLOTS + k] = acc[k];
    }
}
