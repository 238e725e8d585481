// Backward of the projection, the GPU twin of splat-core's backward/project.rs: one
// invocation per Gaussian, from its ten accumulated screen-space gradients to the Gaussian's
// parameters and its contribution to the camera pose (left perturbation ρ, φ). The host sums
// the pose parts.
// Chain: conic → Σ₂ (dΣ⁻¹ = −Σ⁻¹ dΣ Σ⁻¹) → (T = J W, Σ) with Σ₂ = T Σ Tᵀ → J and W →
// camera-frame centre p and pose rotation; Σ = M Mᵀ, M = R S → scales and the quaternion.
// Prepended: dispatch.wgsl, projection.wgsl, splat.wgsl.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> gaussians: array<Gaussian>;
@group(0) @binding(2) var<storage, read> splats: array<Splat>;
// Ten per Gaussian, as rasterize_backward.wgsl accumulated them.
@group(0) @binding(3) var<storage, read> splat_grads: array<f32>;
// Per Gaussian, 24 floats: mean 3, log-scale 3, rotation (x, y, z, w) 4, opacity logit 1,
// sh_dc 3, pose ρ 3, pose φ 3, |dL/d centre| 1, visible (1 or 0) 1, unused 2.
@group(0) @binding(4) var<storage, read_write> out: array<f32>;

const OUT: u32 = 24u;

fn sym2(a: f32, b: f32, c: f32) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(a, b, 0.0), vec3<f32>(b, c, 0.0), vec3<f32>(0.0));
}

// dL/dq (unnormalised) from dL/dR, R = R(q/|q|); g[j][i] is dL/dR at row i, column j.
fn quat_backward(pr: Projection, g: mat3x3<f32>) -> vec4<f32> {
    let x = pr.q_unit.x; let y = pr.q_unit.y; let z = pr.q_unit.z; let w = pr.q_unit.w;
    let v_w = 2.0 * (x * (g[1][2] - g[2][1]) + y * (g[2][0] - g[0][2]) + z * (g[0][1] - g[1][0]));
    let v_x = 2.0 * (y * (g[1][0] + g[0][1]) + z * (g[2][0] + g[0][2]) + w * (g[1][2] - g[2][1]))
        - 4.0 * x * (g[1][1] + g[2][2]);
    let v_y = 2.0 * (x * (g[1][0] + g[0][1]) + z * (g[2][1] + g[1][2]) + w * (g[2][0] - g[0][2]))
        - 4.0 * y * (g[0][0] + g[2][2]);
    let v_z = 2.0 * (x * (g[2][0] + g[0][2]) + y * (g[2][1] + g[1][2]) + w * (g[0][1] - g[1][0]))
        - 4.0 * z * (g[0][0] + g[1][1]);
    let v_unit = vec4<f32>(v_x, v_y, v_z, v_w);
    return (v_unit - pr.q_unit * dot(pr.q_unit, v_unit)) / pr.q_norm;
}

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
    let o = i * OUT;
    for (var k = 0u; k < OUT; k = k + 1u) {
        out[o + k] = 0.0;
    }
    let pr = project_gaussian(gaussians[i]);
    if (footprint_empty(splats[i].footprint) || !pr.valid) {
        return;
    }
    let b = i * 10u;
    let v_mx = splat_grads[b];
    let v_my = splat_grads[b + 1u];
    let v_ca = splat_grads[b + 2u];
    let v_cb = splat_grads[b + 3u];
    let v_cc = splat_grads[b + 4u];
    let v_o = splat_grads[b + 5u];
    let v_rgb = vec3<f32>(splat_grads[b + 6u], splat_grads[b + 7u], splat_grads[b + 8u]);
    let v_depth = splat_grads[b + 9u];
    let p = pr.p;
    let inv_z = 1.0 / p.z;
    let inv_z2 = inv_z * inv_z;
    let rot_w = camera_rotation();

    // Conic → dilated screen covariance; the conic's b sits in both off-diagonal entries.
    let q = sym2(pr.conic.x, pr.conic.y, pr.conic.z);
    let v_sigma2 = (q * sym2(v_ca, 0.5 * v_cb, v_cc) * q) * -1.0;
    let t = pr.jac * rot_w;
    let m = pr.rot * mat3x3<f32>(
        vec3<f32>(pr.scale.x, 0.0, 0.0),
        vec3<f32>(0.0, pr.scale.y, 0.0),
        vec3<f32>(0.0, 0.0, pr.scale.z),
    );
    let cov3 = m * transpose(m);
    let v_cov3 = transpose(t) * v_sigma2 * t;
    let v_t = 2.0 * (v_sigma2 * t * cov3);
    let v_jac = v_t * transpose(rot_w);
    let v_w = transpose(pr.jac) * v_t;

    // Camera-frame centre: through the projected centre, the depth and the Jacobian.
    let fx = cam.focal.x;
    let fy = cam.focal.y;
    var v_p = vec3<f32>(
        v_mx * fx * inv_z,
        v_my * fy * inv_z,
        -(v_mx * fx * p.x + v_my * fy * p.y) * inv_z2 + v_depth,
    );
    v_p.z = v_p.z - (v_jac[0].x * fx + v_jac[1].y * fy) * inv_z2;
    let j02 = v_jac[2].x;
    let j12 = v_jac[2].y;
    if (pr.clamped.x) {
        // J02 = −fx·tx/z with tx fixed by the clamp.
        let tx = -pr.jac[2].x * p.z / fx;
        v_p.z = v_p.z + j02 * fx * tx * inv_z2;
    } else {
        v_p.x = v_p.x - j02 * fx * inv_z2;
        v_p.z = v_p.z + j02 * 2.0 * fx * p.x * inv_z2 * inv_z;
    }
    if (pr.clamped.y) {
        let ty = -pr.jac[2].y * p.z / fy;
        v_p.z = v_p.z + j12 * fy * ty * inv_z2;
    } else {
        v_p.y = v_p.y - j12 * fy * inv_z2;
        v_p.z = v_p.z + j12 * 2.0 * fy * p.y * inv_z2 * inv_z;
    }

    // Σ = M Mᵀ, M = R S.
    let v_m = 2.0 * (v_cov3 * m);
    let rt_vm = transpose(pr.rot) * v_m;
    let v_scale = vec3<f32>(rt_vm[0].x, rt_vm[1].y, rt_vm[2].z);
    let v_rot = mat3x3<f32>(v_m[0] * pr.scale.x, v_m[1] * pr.scale.y, v_m[2] * pr.scale.z);

    // Rotation pose part: W' = (I + [φ]×) W, so dL/dφ is the vee of the antisymmetric part of
    // (dL/dW) Wᵀ; the centre moves by φ × p.
    let h = v_w * transpose(rot_w);
    let phi = vec3<f32>(h[1].z - h[2].y, h[2].x - h[0].z, h[0].y - h[1].x) + cross(p, v_p);

    let mean = transpose(rot_w) * v_p;
    let log_scale = v_scale * pr.scale;
    let rotation = quat_backward(pr, v_rot);
    let opacity = v_o * pr.opacity * (1.0 - pr.opacity);
    let sh = v_rgb * select(vec3<f32>(0.0), vec3<f32>(1.0), pr.color_raw > vec3<f32>(0.0)) * SH_C0;
    let values = array<f32, 22>(
        mean.x, mean.y, mean.z,
        log_scale.x, log_scale.y, log_scale.z,
        rotation.x, rotation.y, rotation.z, rotation.w,
        opacity,
        sh.x, sh.y, sh.z,
        v_p.x, v_p.y, v_p.z,
        phi.x, phi.y, phi.z,
        sqrt(v_mx * v_mx + v_my * v_my),
        1.0,
    );
    for (var k = 0u; k < 22u; k = k + 1u) {
        out[o + k] = values[k];
    }
}
