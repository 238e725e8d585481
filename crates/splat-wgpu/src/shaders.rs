//! The WGSL sources, embedded at build time from the workspace's `shaders/`.

/// EWA projection and footprint, one invocation per Gaussian.
pub const PROJECT: &str = include_str!("../../../shaders/project.wgsl");

/// Every shader with its file name, for validation.
pub const ALL: [(&str, &str); 1] = [("project.wgsl", PROJECT)];
