//! The WGSL sources in this crate's `shaders/`, embedded at build time. A kernel file
//! names the shared files it needs; each constant here is one complete module (shared parts
//! first), and the backward rasterizer comes in two variants, one per accumulation method.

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

/// Forward α-blending, one workgroup per 16×16 tile.
pub const RASTERIZE: &str = module!("splat.wgsl", "tile_pixel.wgsl", "rasterize.wgsl");

/// Backward α-blending, accumulating with native f32 atomics.
pub const RASTERIZE_BACKWARD_ATOMIC: &str = module!(
    "splat.wgsl",
    "tile_pixel.wgsl",
    "rasterize_backward.wgsl",
    "accumulate_atomic.wgsl"
);

/// Backward α-blending, accumulating with a compare-and-swap loop on u32.
pub const RASTERIZE_BACKWARD_CAS: &str = module!(
    "splat.wgsl",
    "tile_pixel.wgsl",
    "rasterize_backward.wgsl",
    "accumulate_cas.wgsl"
);

/// Backward of the projection, one invocation per Gaussian.
pub const PROJECT_BACKWARD: &str = module!(
    "dispatch.wgsl",
    "projection.wgsl",
    "splat.wgsl",
    "project_backward.wgsl"
);

/// Every module (each variant) with a name, for validation.
pub const ALL: [(&str, &str); 9] = [
    ("project", PROJECT),
    ("tile_keys", TILE_KEYS),
    ("scan", SCAN),
    ("radix_sort", RADIX_SORT),
    ("tile_ranges", TILE_RANGES),
    ("rasterize", RASTERIZE),
    (
        "rasterize_backward (f32 atomics)",
        RASTERIZE_BACKWARD_ATOMIC,
    ),
    (
        "rasterize_backward (compare-and-swap)",
        RASTERIZE_BACKWARD_CAS,
    ),
    ("project_backward", PROJECT_BACKWARD),
];
