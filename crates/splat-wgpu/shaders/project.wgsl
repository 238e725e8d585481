// Forward projection: one invocation per Gaussian, writing its screen splat (or a culled one).
// Prepended: dispatch.wgsl, projection.wgsl, splat.wgsl.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> gaussians: array<Gaussian>;
@group(0) @binding(2) var<storage, read_write> splats: array<Splat>;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_workgroup(wid, nwg) * 64u + lid;
    if (i >= cam.count.x) {
        return;
    }
    let pr = project_gaussian(gaussians[i]);
    if (!pr.valid) {
        splats[i] = Splat(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0), vec4<i32>(0, 0, -1, -1));
        return;
    }
    splats[i] = Splat(
        vec4<f32>(pr.mean2d, pr.p.z, pr.opacity),
        vec4<f32>(pr.conic, 1.0),
        vec4<f32>(max(pr.color_raw, vec3<f32>(0.0)), 0.0),
        footprint(pr),
    );
}
