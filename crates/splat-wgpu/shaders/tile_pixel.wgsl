// Shared by rasterize.wgsl and rasterize_backward.wgsl (prepended to each): the parameter
// block both read (the backward pass binds the forward's buffer) and where an invocation of a
// tile workgroup sits. Both kernels bind the tiles' `ranges` (binding 3) that `tile_pixel`
// reads.

struct RasterParams {
    // region x, y, width, height
    region: vec4<u32>,
    // tiles in x, top-K slots (0 = off), 1 when the mask is used, full image width
    opts: vec4<u32>,
    // background r, g, b, min_alpha
    background: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: RasterParams;

struct TilePixel {
    // pixel in the region (row-major index `index` when `inside`)
    rx: u32,
    ry: u32,
    inside: bool,
    index: u32,
    // image coordinates of the pixel centre
    pixel: vec2<f32>,
    // the tile's [start, end) into the sorted splat ids
    range: vec2<u32>,
}

fn tile_pixel(tile: vec3<u32>, local: vec3<u32>) -> TilePixel {
    var p: TilePixel;
    p.rx = tile.x * TILE + local.x;
    p.ry = tile.y * TILE + local.y;
    p.inside = p.rx < params.region.z && p.ry < params.region.w;
    p.index = p.ry * params.region.z + p.rx;
    p.pixel = vec2<f32>(f32(params.region.x + p.rx), f32(params.region.y + p.ry));
    p.range = ranges[tile.y * params.opts.x + tile.x];
    return p;
}
