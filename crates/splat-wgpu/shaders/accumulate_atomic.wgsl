// Gradient accumulation with native f32 atomics (wgpu feature SHADER_FLOAT32_ATOMIC).
// One of the two accumulation variants appended to rasterize_backward.wgsl.

@group(0) @binding(8) var<storage, read_write> grads: array<atomic<f32>>;

fn accumulate(i: u32, v: f32) {
    atomicAdd(&grads[i], v);
}
