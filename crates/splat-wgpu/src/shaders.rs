//! The WGSL sources in this crate's `shaders/`, embedded at build time. A kernel file
//! names the shared files it needs; each constant here is one complete module (shared parts
//! first).

macro_rules! module {
    ($($file:literal),+ $(,)?) => {
        concat!($(include_str!(concat!("../shaders/", $file)), "\n"),+)
    };
}

/// EWA projection and footprint, one invocation per Gaussian.
pub const PROJECT: &str = module!(
    "dispatch.wgsl",
    "projection.wgsl",
    "splat.wgsl",
    "project.wgsl"
);

/// Tiles per footprint (`count`) and the (tile, depth) keys of every intersection (`emit`).
pub const TILE_KEYS: &str = module!("dispatch.wgsl", "splat.wgsl", "tile_keys.wgsl");

/// Exclusive prefix sum of u32 (`scan_blocks`, `add_offsets`).
pub const SCAN: &str = module!("dispatch.wgsl", "scan.wgsl");

/// One 8-bit pass of the stable radix sort (`histogram`, `scatter`).
pub const RADIX_SORT: &str = module!("dispatch.wgsl", "radix_sort.wgsl");

/// Per-tile ranges of the sorted intersections.
pub const TILE_RANGES: &str = module!("dispatch.wgsl", "tile_ranges.wgsl");

/// Each sorted intersection's Gaussian, and where each emitted key was sorted to.
pub const TILE_IDS: &str = module!("dispatch.wgsl", "tile_ids.wgsl");

/// Forward α-blending, one workgroup per 16×16 tile.
pub const RASTERIZE: &str = module!("splat.wgsl", "tile_pixel.wgsl", "rasterize.wgsl");

/// Backward α-blending: each tile's partial sums per splat.
pub const RASTERIZE_BACKWARD: &str =
    module!("splat.wgsl", "tile_pixel.wgsl", "rasterize_backward.wgsl");

/// Each splat's partial sums added in a fixed order.
pub const REDUCE_GRADS: &str = module!("dispatch.wgsl", "reduce_grads.wgsl");

/// Backward of the projection, one invocation per Gaussian.
pub const PROJECT_BACKWARD: &str = module!(
    "dispatch.wgsl",
    "projection.wgsl",
    "splat.wgsl",
    "project_backward.wgsl"
);

/// Every module with a name, for validation.
pub const ALL: [(&str, &str); 10] = [
    ("project", PROJECT),
    ("tile_keys", TILE_KEYS),
    ("scan", SCAN),
    ("radix_sort", RADIX_SORT),
    ("tile_ranges", TILE_RANGES),
    ("tile_ids", TILE_IDS),
    ("rasterize", RASTERIZE),
    ("rasterize_backward", RASTERIZE_BACKWARD),
    ("reduce_grads", REDUCE_GRADS),
    ("project_backward", PROJECT_BACKWARD),
];
