// Backward of rasterize.wgsl, the GPU twin of splat-core's backward/rasterize.rs: one
// workgroup per tile, one invocation per pixel, the tile's splats back to front from the
// furthest any pixel blended, recovering T_i = T_{i+1} / (1 − α_i) from the final T.
// For C = Σ c_i α_i T_i + T_N·bg and B_i = Σ_{j>i} c_j α_j T_j:
// ∂C/∂α_i = c_i T_i − (B_i + T_N·bg)/(1 − α_i) (depth alike, without background), and
// ∂A/∂α_i = T_N/(1 − α_i) for A = 1 − T_N. A clamped α (0.99) does not depend on the splat.
// Per splat, the pixels' ten screen-space gradients are summed in workgroup memory (a fixed
// tree) and stored as the tile's partial sums in the intersection's own slots. No atomics:
// reduce_grads.wgsl then adds each splat's tiles in a fixed order, where atomic adds across
// tiles would add in whatever order the GPU ran them and differ in the last bits from run to
// run.
// Prepended: splat.wgsl, tile_pixel.wgsl.

// Screen-space gradients per splat, in slot order.
const SLOTS: u32 = 10u;

@group(0) @binding(1) var<storage, read> splats: array<Splat>;
@group(0) @binding(2) var<storage, read> ids: array<u32>;
@group(0) @binding(3) var<storage, read> ranges: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read> t_final: array<f32>;
@group(0) @binding(5) var<storage, read> last: array<u32>;
// Per region pixel: dL/d colour r, g, b and dL/d alpha; dL/d depth.
@group(0) @binding(6) var<storage, read> v_color_alpha: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> v_depth: array<f32>;
// Per sorted intersection, its tile's ten sums (zero where the tile's pixels stopped before
// reaching it: the host clears the buffer).
@group(0) @binding(8) var<storage, read_write> partials: array<f32>;

// Per invocation, the ten gradients of the current splat: centre x, y, conic a, b, c,
// opacity, colour r, g, b, depth (splat-core's SplatGrad order).
var<workgroup> sums: array<array<f32, 256>, 10>;
var<workgroup> tile_last: atomic<u32>;
var<workgroup> tile_count: u32;

@compute @workgroup_size(16, 16)
fn main(
    @builtin(workgroup_id) tile: vec3<u32>,
    @builtin(local_invocation_id) local: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let tp = tile_pixel(tile, local);
    let pixel = tp.pixel;
    let range = tp.range;
    let bg = params.background.xyz;
    let min_alpha = params.background.w;
    var tn = 1.0;
    var n_last = 0u;
    var v_c = vec4<f32>(0.0);
    var v_d = 0.0;
    if (tp.inside) {
        let i = tp.index;
        tn = t_final[i];
        n_last = last[i];
        if (n_last > 0u) {
            v_c = v_color_alpha[i];
            v_d = v_depth[i];
        }
    }
    atomicMax(&tile_last, n_last);
    workgroupBarrier();
    if (lid == 0u) {
        tile_count = atomicLoad(&tile_last);
    }
    let n = workgroupUniformLoad(&tile_count);
    var t = tn;
    var behind = vec3<f32>(0.0);
    var behind_d = 0.0;
    for (var j = n; j > 0u; j = j - 1u) {
        let idx = j - 1u;
        let id = ids[range.x + idx];
        let s = splats[id];
        let dxy = pixel - s.centre.xy;
        let dx = dxy.x;
        let dy = dxy.y;
        let power = splat_power(s, dxy);
        let g = exp(power);
        let alpha = min(ALPHA_MAX, s.centre.w * g);
        let ok = power <= 0.0 && alpha >= min_alpha && idx < n_last;
        let inv = 1.0 / (1.0 - alpha);
        let t_i = t * inv;
        let w = alpha * t_i;
        let v_alpha = dot(v_c.xyz, s.color.xyz * t_i - (behind + tn * bg) * inv)
            + v_d * (s.centre.z * t_i - behind_d * inv)
            + v_c.w * tn * inv;
        let live = ok && s.centre.w * g < ALPHA_MAX;
        var v_power = 0.0;
        var v_o = 0.0;
        if (live) {
            v_power = alpha * v_alpha;
            v_o = g * v_alpha;
        }
        var w_ok = 0.0;
        if (ok) {
            w_ok = w;
            t = t_i;
        }
        let conic = s.conic.xyz;
        sums[0][lid] = v_power * (conic.x * dx + conic.y * dy);
        sums[1][lid] = v_power * (conic.z * dy + conic.y * dx);
        sums[2][lid] = v_power * (-0.5 * dx * dx);
        sums[3][lid] = v_power * (-dx * dy);
        sums[4][lid] = v_power * (-0.5 * dy * dy);
        sums[5][lid] = v_o;
        sums[6][lid] = v_c.x * w_ok;
        sums[7][lid] = v_c.y * w_ok;
        sums[8][lid] = v_c.z * w_ok;
        sums[9][lid] = v_d * w_ok;
        behind = behind + s.color.xyz * w_ok;
        behind_d = behind_d + s.centre.z * w_ok;
        workgroupBarrier();
        for (var stride = 128u; stride > 0u; stride = stride / 2u) {
            if (lid < stride) {
                for (var k = 0u; k < SLOTS; k = k + 1u) {
                    sums[k][lid] = sums[k][lid] + sums[k][lid + stride];
                }
            }
            workgroupBarrier();
        }
        if (lid == 0u) {
            let b = (range.x + idx) * SLOTS;
            for (var k = 0u; k < SLOTS; k = k + 1u) {
                partials[b + k] = sums[k][0];
            }
        }
        workgroupBarrier();
    }
}
