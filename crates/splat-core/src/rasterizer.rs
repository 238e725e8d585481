//! The backend-neutral renderer interface: what mapping and tracking call, implemented here
//! by the CPU reference ([`CpuRasterizer`]) and by splat-wgpu on GPUs.

use crate::{Camera, GaussianCloud, Gradients, ImageGrads, Render, RenderOptions, Result};

/// A differentiable Gaussian rasterizer: forward images (eq. 2) and the backward pass of a view
/// it rendered. Every backend applies [`crate::render::check_inputs`] and returns what
/// [`crate::render`] and [`Render::backward`] define, within the tolerances its parity tests
/// state.
pub trait Rasterizer {
    /// Short backend name for logs and summaries (`"cpu"`, `"wgpu"`).
    fn name(&self) -> &'static str;

    /// Renders `cloud` seen by `camera`.
    ///
    /// # Errors
    /// Bad input as [`crate::render`] reports it, or [`crate::Error::Backend`] when the device
    /// fails.
    fn render(
        &mut self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> Result<Render>;

    /// Backpropagates image gradients through `view`, which this rasterizer rendered from
    /// `cloud`. A backend that keeps its forward state on a device may accept only its most
    /// recent view, and says so with an error.
    ///
    /// # Errors
    /// As [`Render::backward`], an error for a view from another backend (or a stale one),
    /// or [`crate::Error::Backend`] when the device fails.
    fn backward(
        &mut self,
        view: &Render,
        cloud: &GaussianCloud,
        grads: &ImageGrads,
    ) -> Result<Gradients>;
}

/// splat-core's multi-threaded CPU rasterizer behind the [`Rasterizer`] interface.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuRasterizer;

impl Rasterizer for CpuRasterizer {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn render(
        &mut self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> Result<Render> {
        crate::render(cloud, camera, opts)
    }

    fn backward(
        &mut self,
        view: &Render,
        cloud: &GaussianCloud,
        grads: &ImageGrads,
    ) -> Result<Gradients> {
        view.backward(cloud, grads)
    }
}
