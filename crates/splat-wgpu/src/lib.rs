//! GPU backend of the pgslam Gaussian rasterizer: WGSL compute kernels (in the workspace's
//! `shaders/`) run through wgpu, checked against splat-core, the CPU oracle.
//!
//! Status:
//! - [`Gpu::project`]: the projection kernel (`shaders/project.wgsl`, the twin of splat-core's
//!   EWA projection and footprint), matching [`splat_core::project_splats`] on Mesa's
//!   lavapipe.
//! - [`Gpu::render`]: forward colour, depth and alpha (`shaders/rasterize.wgsl`, one workgroup
//!   per 16×16 tile), matching [`splat_core::render`]. The tile binning and depth sort still
//!   run on the host between the two kernels.
//! - Not built yet: GPU binning and radix sort, top-K contributors, masks and regions, the
//!   backward pass, persistent buffers, the `Rasterizer` trait and `pgslam --backend`.
//!
//! ```no_run
//! # fn f(cloud: &splat_core::GaussianCloud, camera: &splat_core::Camera) -> Result<(), splat_wgpu::Error> {
//! let gpu = splat_wgpu::Gpu::new()?;
//! let splats = gpu.project(cloud, camera, &splat_core::RenderOptions::default())?;
//! # Ok(()) }
//! ```

mod context;
mod project;
mod rasterize;
pub mod shaders;

pub use context::{Error, Gpu};
pub use rasterize::GpuRender;
