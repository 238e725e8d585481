// Exclusive prefix sum of u32, in place, 256 entries per workgroup: `scan_blocks` scans each
// block (Hillis–Steele in workgroup memory) and writes the block's total to `sums`; the host
// scans `sums` the same way (recursively) and `add_offsets` adds each block's offset.
// Prepended: dispatch.wgsl.

struct Params {
    // entries, blocks of 256 entries (the launch may hold more workgroups), unused ×2
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;

const BLOCK: u32 = 256u;
var<workgroup> tmp: array<u32, 256>;

@compute @workgroup_size(256)
fn scan_blocks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = linear_workgroup(wid, nwg);
    if (block >= params.n.y) {
        return;
    }
    let i = block * BLOCK + lid;
    var x = 0u;
    if (i < params.n.x) {
        x = data[i];
    }
    tmp[lid] = x;
    workgroupBarrier();
    for (var stride = 1u; stride < BLOCK; stride = stride * 2u) {
        var add = 0u;
        if (lid >= stride) {
            add = tmp[lid - stride];
        }
        workgroupBarrier();
        tmp[lid] = tmp[lid] + add;
        workgroupBarrier();
    }
    if (i < params.n.x) {
        data[i] = tmp[lid] - x;
    }
    if (lid == BLOCK - 1u) {
        sums[block] = tmp[lid];
    }
}

@compute @workgroup_size(256)
fn add_offsets(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = linear_workgroup(wid, nwg);
    let i = block * BLOCK + lid;
    if (block < params.n.y && i < params.n.x) {
        data[i] = data[i] + sums[block];
    }
}
