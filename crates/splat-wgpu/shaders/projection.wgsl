// Shared by project.wgsl and project_backward.wgsl (prepended to each): the camera uniform,
// the Gaussian layout and the EWA projection of one Gaussian, the GPU twin of splat-core's
// project.rs (same clamps, dilation and culling).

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
    // render region x, y, width, height (footprints are clipped to it)
    region: vec4<u32>,
    // Gaussian count, unused ×3
    count: vec4<u32>,
}

struct Gaussian {
    mean: vec4<f32>,
    log_scale: vec4<f32>,
    // x, y, z, w
    rotation: vec4<f32>,
    // opacity logit, sh_dc r, g, b
    opacity_color: vec4<f32>,
}

// Everything the projection computes; the backward pass recomputes it rather than storing it.
struct Projection {
    valid: bool,
    p: vec3<f32>,
    q_unit: vec4<f32>,
    q_norm: f32,
    rot: mat3x3<f32>,
    scale: vec3<f32>,
    jac: mat3x3<f32>,
    clamped: vec2<bool>,
    // dilated screen covariance a, b, c
    cov2: vec3<f32>,
    mean2d: vec2<f32>,
    conic: vec3<f32>,
    opacity: f32,
    color_raw: vec3<f32>,
}

const SH_C0: f32 = 0.28209479177387814;

fn quat_to_mat(q: vec4<f32>) -> mat3x3<f32> {
    let x = q.x; let y = q.y; let z = q.z; let w = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    );
}

fn camera_rotation() -> mat3x3<f32> {
    return mat3x3<f32>(cam.rot0.xyz, cam.rot1.xyz, cam.rot2.xyz);
}

fn project_gaussian(g: Gaussian) -> Projection {
    var pr: Projection;
    pr.valid = false;
    let rot_w = camera_rotation();
    let p = rot_w * g.mean.xyz + cam.trans.xyz;
    pr.p = p;
    // Positive comparisons, so that NaN culls (as on the CPU).
    if (!(p.z > cam.planes.x && p.z < cam.planes.y)) {
        return pr;
    }
    let opacity = 1.0 / (1.0 + exp(-g.opacity_color.x));
    if (!(opacity >= cam.planes.z)) {
        return pr;
    }
    let q_norm = length(g.rotation);
    if (!(q_norm > 1e-12)) {
        return pr;
    }
    pr.q_norm = q_norm;
    pr.q_unit = g.rotation / q_norm;
    pr.rot = quat_to_mat(pr.q_unit);
    pr.scale = exp(g.log_scale.xyz);
    let m = mat3x3<f32>(pr.rot[0] * pr.scale.x, pr.rot[1] * pr.scale.y, pr.rot[2] * pr.scale.z);
    let fx = cam.focal.x;
    let fy = cam.focal.y;
    let inv_z = 1.0 / p.z;
    let ux = p.x * inv_z;
    let uy = p.y * inv_z;
    let tx = clamp(ux, -cam.limits.x, cam.limits.y);
    let ty = clamp(uy, -cam.limits.z, cam.limits.w);
    pr.clamped = vec2<bool>(tx != ux, ty != uy);
    pr.jac = mat3x3<f32>(
        vec3<f32>(fx * inv_z, 0.0, 0.0),
        vec3<f32>(0.0, fy * inv_z, 0.0),
        vec3<f32>(-fx * tx * inv_z, -fy * ty * inv_z, 0.0),
    );
    let tm = pr.jac * rot_w * m;
    let s2 = tm * transpose(tm);
    let a = s2[0].x + cam.planes.w;
    let b = s2[1].x;
    let c = s2[1].y + cam.planes.w;
    let det = a * c - b * b;
    if (!(det > 0.0)) {
        return pr;
    }
    let inv_det = 1.0 / det;
    pr.cov2 = vec3<f32>(a, b, c);
    pr.conic = vec3<f32>(c * inv_det, -b * inv_det, a * inv_det);
    pr.mean2d = vec2<f32>(fx * ux + cam.focal.z, fy * uy + cam.focal.w);
    pr.opacity = opacity;
    pr.color_raw = vec3<f32>(0.5) + SH_C0 * g.opacity_color.yzw;
    pr.valid = true;
    return pr;
}

// Pixels where o·G ≥ α_min: o·exp(−r²/2) = α_min ⇔ r² = 2 ln(o / α_min), boxed and clipped
// to the render region (inclusive; empty when x1 < x0).
fn footprint(pr: Projection) -> vec4<i32> {
    let r2 = 2.0 * log(pr.opacity / cam.planes.z);
    let rx = sqrt(r2 * pr.cov2.x);
    let ry = sqrt(r2 * pr.cov2.z);
    let lo = vec2<i32>(cam.region.xy);
    let hi = lo + vec2<i32>(cam.region.zw) - vec2<i32>(1);
    return vec4<i32>(
        max(i32(ceil(pr.mean2d.x - rx)), lo.x),
        max(i32(ceil(pr.mean2d.y - ry)), lo.y),
        min(i32(floor(pr.mean2d.x + rx)), hi.x),
        min(i32(floor(pr.mean2d.y + ry)), hi.y),
    );
}
