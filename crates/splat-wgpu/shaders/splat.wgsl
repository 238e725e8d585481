// Shared by the kernels after projection (prepended to each): the screen-space splat the
// projection writes, and the blend rules of splat-core's rasterize.rs — α = min(0.99, o·G),
// skipped where power > 0 or α < α_min; a pixel stops at the first splat that would push T
// below 1e-4.

struct Splat {
    // mx, my, depth, opacity
    centre: vec4<f32>,
    // conic a, b, c, valid (1.0 or 0.0)
    conic: vec4<f32>,
    // colour r, g, b (clamped at 0), unused
    color: vec4<f32>,
    // footprint x0, y0, x1, y1 (inclusive; empty when x1 < x0)
    footprint: vec4<i32>,
}

const ALPHA_MAX: f32 = 0.99;
const T_MIN: f32 = 1e-4;
const TILE: u32 = 16u;

// power = −½(a dx² + c dy²) − b dx dy at offset d = pixel − centre.
fn splat_power(s: Splat, d: vec2<f32>) -> f32 {
    return d.x * (-0.5 * s.conic.x * d.x - s.conic.y * d.y) - 0.5 * s.conic.z * d.y * d.y;
}

fn footprint_empty(f: vec4<i32>) -> bool {
    return f.z < f.x || f.w < f.y;
}
