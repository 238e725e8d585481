// Shared by the one-dimensional kernels (prepended to each). A launch wider than one dispatch
// dimension allows (65 535 workgroups on most adapters) is split by the host into rows of
// workgroups; this is the linear workgroup index across them.

fn linear_workgroup(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}
