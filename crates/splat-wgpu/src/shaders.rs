//! The WGSL sources, embedded at build time from the workspace's `shaders/`.

/// EWA projection and footprint, one invocation per Gaussian.
pub const PROJECT: &str = include_str!("../../../shaders/project.wgsl");

/// Forward α-blending, one workgroup per 16×16 tile.
pub const RASTERIZE: &str = include_str!("../../../shaders/rasterize.wgsl");

/// Every shader with its file name, for validation.
pub const ALL: [(&str, &str); 2] = [("project.wgsl", PROJECT), ("rasterize.wgsl", RASTERIZE)];
