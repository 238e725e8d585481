// EWA projection of 3D Gaussians to screen-space splats, the GPU twin of splat-core's
// project.rs (same clamps, dilation, culling and footprint rule). One invocation per Gaussian.

struct Camera {
    // Columns of the rotation of camera_from_world (w unused), then its translation.
    rot0: vec4<f32>,
    rot1: vec4<f32>,
    rot2: vec4<f32>,
    trans: vec4<f32>,
    // fx, fy, cx, cy
    focal: vec4<f32>,
    // Jacobian clamp limits: -x, +x, -y, +y (in x/z, y/z)
    limits: vec4<f32>,
    // near, far, min_alpha, dilation
    planes: vec4<f32>,
    // width, height, count, unused
    size: vec4<u32>,
}

struct Gaussian {
    mean: vec4<f32>,
    log_scale: vec4<f32>,
    // x, y, z, w
    rotation: vec4<f32>,
    // opacity logit, sh_dc r, g, b
    opacity_color: vec4<f32>,
}

struct Splat {
    // mx, my, depth, opacity
    centre: vec4<f32>,
    // conic a, b, c, valid (1.0 or 0.0)
    conic: vec4<f32>,
    // colour r, g, b, unused
    color: vec4<f32>,
    // footprint x0, y0, x1, y1 (inclusive; empty when x1 < x0)
    footprint: vec4<i32>,
}

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> gaussians: array<Gaussian>;
@group(0) @binding(2) var<storage, read_write> splats: array<Splat>;

const SH_C0: f32 = 0.28209479177387814;

fn culled() -> Splat {
    return Splat(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0), vec4<i32>(0, 0, -1, -1));
}

fn quat_to_mat(q: vec4<f32>) -> mat3x3<f32> {
    let x = q.x; let y = q.y; let z = q.z; let w = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    );
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= cam.size.z) {
        return;
    }
    let g = gaussians[i];
    let rot_w = mat3x3<f32>(cam.rot0.xyz, cam.rot1.xyz, cam.rot2.xyz);
    let p = rot_w * g.mean.xyz + cam.trans.xyz;
    let near = cam.planes.x;
    let far = cam.planes.y;
    let min_alpha = cam.planes.z;
    // Positive comparisons, so that NaN culls (as on the CPU).
    if (!(p.z > near && p.z < far)) {
        splats[i] = culled();
        return;
    }
    let opacity = 1.0 / (1.0 + exp(-g.opacity_color.x));
    if (!(opacity >= min_alpha)) {
        splats[i] = culled();
        return;
    }
    let q_norm = length(g.rotation);
    if (!(q_norm > 1e-12)) {
        splats[i] = culled();
        return;
    }
    let r = quat_to_mat(g.rotation / q_norm);
    let s = exp(g.log_scale.xyz);
    let m = mat3x3<f32>(r[0] * s.x, r[1] * s.y, r[2] * s.z);
    let fx = cam.focal.x; let fy = cam.focal.y;
    let inv_z = 1.0 / p.z;
    let ux = p.x * inv_z;
    let uy = p.y * inv_z;
    let tx = clamp(ux, -cam.limits.x, cam.limits.y);
    let ty = clamp(uy, -cam.limits.z, cam.limits.w);
    let jac = mat3x3<f32>(
        vec3<f32>(fx * inv_z, 0.0, 0.0),
        vec3<f32>(0.0, fy * inv_z, 0.0),
        vec3<f32>(-fx * tx * inv_z, -fy * ty * inv_z, 0.0),
    );
    let tm = jac * rot_w * m;
    let s2 = tm * transpose(tm);
    let a = s2[0].x + cam.planes.w;
    let b = s2[1].x;
    let c = s2[1].y + cam.planes.w;
    let det = a * c - b * b;
    if (!(det > 0.0)) {
        splats[i] = culled();
        return;
    }
    let inv_det = 1.0 / det;
    let mx = fx * ux + cam.focal.z;
    let my = fy * uy + cam.focal.w;
    let color = max(vec3<f32>(0.5) + SH_C0 * g.opacity_color.yzw, vec3<f32>(0.0));
    // Footprint: o·exp(−r²/2) = α_min ⇔ r² = 2 ln(o / α_min), boxed and clipped to the image.
    let r2 = 2.0 * log(opacity / min_alpha);
    let rx = sqrt(r2 * a);
    let ry = sqrt(r2 * c);
    let w = i32(cam.size.x);
    let h = i32(cam.size.y);
    let fp = vec4<i32>(
        max(i32(ceil(mx - rx)), 0),
        max(i32(ceil(my - ry)), 0),
        min(i32(floor(mx + rx)), w - 1),
        min(i32(floor(my + ry)), h - 1),
    );
    splats[i] = Splat(
        vec4<f32>(mx, my, p.z, opacity),
        vec4<f32>(c * inv_det, -b * inv_det, a * inv_det, 1.0),
        vec4<f32>(color, 0.0),
        fp,
    );
}
