// Forward rasterisation (eq. 2), the GPU twin of splat-core's rasterize.rs: one workgroup per
// 16×16 tile, one invocation per pixel, blending the tile's splats front to back with the same
// rules — α = min(0.99, o·exp(power)), skipped where power > 0 or α < α_min, and the pixel stops
// at the first splat that would push T below 1e-4 (not blended).

struct Params {
    // image width, height, tiles in x, unused
    size: vec4<u32>,
    // background r, g, b, min_alpha
    background: vec4<f32>,
}

struct Splat {
    centre: vec4<f32>,   // mx, my, depth, opacity
    conic: vec4<f32>,    // a, b, c, valid
    color: vec4<f32>,    // r, g, b, unused
    footprint: vec4<i32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;
// Splat indices of all tiles, front to back within each tile.
@group(0) @binding(2) var<storage, read> ids: array<u32>;
// Per tile: [start, end) into `ids`.
@group(0) @binding(3) var<storage, read> ranges: array<vec2<u32>>;
// Per pixel: colour r, g, b and alpha; then depth (Σ w·d) in a second buffer.
@group(0) @binding(4) var<storage, read_write> color_alpha: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> depth: array<f32>;

const ALPHA_MAX: f32 = 0.99;
const T_MIN: f32 = 1e-4;

@compute @workgroup_size(16, 16)
fn main(@builtin(workgroup_id) tile: vec3<u32>, @builtin(local_invocation_id) local: vec3<u32>) {
    let x = tile.x * 16u + local.x;
    let y = tile.y * 16u + local.y;
    if (x >= params.size.x || y >= params.size.y) {
        return;
    }
    let range = ranges[tile.y * params.size.z + tile.x];
    let px = f32(x);
    let py = f32(y);
    let min_alpha = params.background.w;
    var t = 1.0;
    var c = vec3<f32>(0.0);
    var d = 0.0;
    for (var k = range.x; k < range.y; k = k + 1u) {
        let s = splats[ids[k]];
        let dx = px - s.centre.x;
        let dy = py - s.centre.y;
        let power = dx * (-0.5 * s.conic.x * dx - s.conic.y * dy) - 0.5 * s.conic.z * dy * dy;
        if (power > 0.0) {
            continue;
        }
        let alpha = min(ALPHA_MAX, s.centre.w * exp(power));
        if (alpha < min_alpha) {
            continue;
        }
        let next_t = t * (1.0 - alpha);
        if (next_t < T_MIN) {
            break;
        }
        let w = alpha * t;
        c = c + w * s.color.xyz;
        d = d + w * s.centre.z;
        t = next_t;
    }
    let i = y * params.size.x + x;
    color_alpha[i] = vec4<f32>(c + t * params.background.xyz, 1.0 - t);
    depth[i] = d;
}
