// Forward rasterisation (eq. 2), the GPU twin of splat-core's rasterize.rs: one workgroup per
// 16×16 tile of the render region, one invocation per pixel, blending the tile's splats front
// to back (rules in splat.wgsl). Also keeps what the backward pass needs (final T and the
// index of the last splat blended), the top-K blend weights when asked, and counts fragments.
// Prepended: splat.wgsl, tile_pixel.wgsl.

const MAX_TOP_K: u32 = 16u;

@group(0) @binding(1) var<storage, read> splats: array<Splat>;
// Splat indices of all tiles, front to back within each tile.
@group(0) @binding(2) var<storage, read> ids: array<u32>;
// Per tile: [start, end) into `ids`.
@group(0) @binding(3) var<storage, read> ranges: array<vec2<u32>>;
// Full-image pixel selection (nonzero = render), read only when opts.z is 1.
@group(0) @binding(4) var<storage, read> mask: array<u32>;
// Per region pixel (row-major): colour r, g, b and alpha; depth Σ w·d; final T; 1 + index in
// the tile's list of the last splat blended (0 = none); top-K ids and weights.
@group(0) @binding(5) var<storage, read_write> color_alpha: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> depth: array<f32>;
@group(0) @binding(7) var<storage, read_write> t_final: array<f32>;
@group(0) @binding(8) var<storage, read_write> last: array<u32>;
@group(0) @binding(9) var<storage, read_write> top_ids: array<u32>;
@group(0) @binding(10) var<storage, read_write> top_weights: array<f32>;
// [0]: fragments (pixel, splat evaluations), wrapping at 2³².
@group(0) @binding(11) var<storage, read_write> counters: array<atomic<u32>>;

var<workgroup> tile_fragments: atomic<u32>;

@compute @workgroup_size(16, 16)
fn main(
    @builtin(workgroup_id) tile: vec3<u32>,
    @builtin(local_invocation_id) local: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let tp = tile_pixel(tile, local);
    let range = tp.range;
    let pixel = tp.pixel;
    var selected = tp.inside;
    if (tp.inside && params.opts.z == 1u) {
        let y = params.region.y + tp.ry;
        selected = mask[y * params.opts.w + params.region.x + tp.rx] != 0u;
    }
    let k_slots = params.opts.y;
    let min_alpha = params.background.w;
    var top_i: array<u32, MAX_TOP_K>;
    var top_w: array<f32, MAX_TOP_K>;
    for (var k = 0u; k < MAX_TOP_K; k = k + 1u) {
        top_i[k] = 0xffffffffu;
    }
    var t = 1.0;
    var c = vec3<f32>(0.0);
    var d = 0.0;
    var n_last = 0u;
    var evaluated = 0u;
    if (selected) {
        for (var k = range.x; k < range.y; k = k + 1u) {
            let id = ids[k];
            let s = splats[id];
            evaluated = evaluated + 1u;
            let power = splat_power(s, pixel - s.centre.xy);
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
            n_last = k - range.x + 1u;
            // Insert into the heaviest-first list (ties keep the earlier splat first).
            var pos = k_slots;
            for (var j = 0u; j < k_slots; j = j + 1u) {
                if (w > top_w[j]) {
                    pos = j;
                    break;
                }
            }
            if (pos < k_slots) {
                for (var j = k_slots - 1u; j > pos; j = j - 1u) {
                    top_i[j] = top_i[j - 1u];
                    top_w[j] = top_w[j - 1u];
                }
                top_i[pos] = id;
                top_w[pos] = w;
            }
        }
    }
    atomicAdd(&tile_fragments, evaluated);
    workgroupBarrier();
    if (lid == 0u) {
        atomicAdd(&counters[0], atomicLoad(&tile_fragments));
    }
    if (!tp.inside) {
        return;
    }
    let i = tp.index;
    if (selected) {
        color_alpha[i] = vec4<f32>(c + t * params.background.xyz, 1.0 - t);
        depth[i] = d;
    } else {
        color_alpha[i] = vec4<f32>(0.0);
        depth[i] = 0.0;
    }
    t_final[i] = t;
    last[i] = n_last;
    for (var j = 0u; j < k_slots; j = j + 1u) {
        top_ids[i * k_slots + j] = top_i[j];
        top_weights[i * k_slots + j] = top_w[j];
    }
}
