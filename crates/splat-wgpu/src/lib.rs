//! GPU backend of the pgslam Gaussian rasterizer: WGSL compute kernels (in the workspace's
//! `shaders/`) run through wgpu, checked against splat-core, the CPU oracle.
//!
//! Status: the projection kernel (`shaders/project.wgsl`, the twin of splat-core's EWA
//! projection and footprint) runs and matches [`splat_core::project_splats`] on Mesa's
//! lavapipe. Tile binning, the GPU sort, forward rasterisation and the backward pass are not
//! built yet.
//!
//! ```no_run
//! # fn f(cloud: &splat_core::GaussianCloud, camera: &splat_core::Camera) -> Result<(), splat_wgpu::Error> {
//! let gpu = splat_wgpu::Gpu::new()?;
//! let splats = gpu.project(cloud, camera, &splat_core::RenderOptions::default())?;
//! # Ok(()) }
//! ```

mod context;
mod project;
pub mod shaders;

pub use context::{Error, Gpu};
