//! GPU backend of the pgslam Gaussian rasterizer: WGSL compute kernels (in this crate's
//! `shaders/`) run through wgpu, checked against splat-core, the CPU oracle.
//!
//! [`GpuRasterizer`] implements [`splat_core::Rasterizer`], so mapping and tracking run on
//! either backend. The pipeline per render:
//!
//! ```text
//! project ─▶ tile counts ─▶ prefix sum ─▶ (tile, depth) keys ─▶ radix sort ─▶ tile ranges
//!         ─▶ tile ids ─▶ rasterize (colour, depth, alpha, top-K, final T)
//! backward: rasterize_backward (per-tile sums) ─▶ reduce_grads ─▶ project_backward
//! ```
//! Buffers persist across calls (they grow, never shrink), so an optimisation loop allocates
//! only on its first step. Each tile stores its sums per splat in the intersection's own
//! slots, and each splat's are added in the order its keys were emitted, never by atomics in
//! the order the device ran the tiles: gradients, like renders, repeat bit for bit, as
//! splat-core's do (they differ from splat-core's by rounding; see the parity tests).
//!
//! ```no_run
//! # fn f(cloud: &splat_core::GaussianCloud, camera: &splat_core::Camera) -> splat_core::Result<()> {
//! use splat_core::Rasterizer;
//! let mut gpu = splat_wgpu::GpuRasterizer::new(splat_wgpu::Gpu::new()?);
//! let view = gpu.render(cloud, camera, &splat_core::RenderOptions::default())?;
//! # Ok(()) }
//! ```

mod bin;
mod bytes;
mod context;
mod pool;
mod project;
mod rasterizer;
pub mod shaders;

pub use context::{Error, Gpu, GpuOptions};
pub use rasterizer::GpuRasterizer;
