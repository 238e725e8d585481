//! Exact, fast CPU differentiable Gaussian-splatting rasterizer with pose gradients: the
//! reference renderer of pgslam.
//!
//! # Concepts
//! - **Gaussian** (eq. 1): centre μ, covariance Σ = R S Sᵀ Rᵀ from a rotation and per-axis
//!   scales, opacity o, colour from SH coefficients. Stored pre-activation in [`GaussianCloud`].
//! - **Renderer** π[G] (eq. 2): colour c_p, depth d_p = Σ d_i α_i T_i and alpha of every pixel,
//!   by front-to-back blending of the projected (EWA) splats of a [`Camera`].
//! - **Backward**: exact gradients of a loss on those images with respect to every Gaussian
//!   parameter and to the camera pose (a twist, see [`pose`]), for mapping and tracking.
//! - **Appearance constraint** (eq. 3): [`loss`] has L1, SSIM, L_P and the depth L1.
//!
//! # Data flow
//! ```text
//! GaussianCloud + Camera ─ project ─▶ splats ─ bin (16×16 tiles, depth order) ─▶ blend ─▶ Render
//!        ▲                                                                              │
//!        └── Adam (optim) ◀── Gradients ◀── Render::backward ◀── ImageGrads ◀── loss ◀──┘
//! ```
//!
//! # Determinism
//! Forward images, top-K lists and all gradients are bitwise identical for any rayon thread
//! count: tiles are independent, per-Gaussian sums run in the fixed sorted-intersection order,
//! and the pose sum adds fixed blocks of Gaussians in order.
//!
//! # Modules
//! [`camera`], [`pose`], [`image`], [`gaussians`], [`render`] (forward), [`backward`],
//! [`loss`], [`optim`], [`ply`], [`rasterizer`] (the backend interface).

pub mod backward;
mod bin;
pub mod camera;
mod error;
mod fastmath;
pub mod gaussians;
pub mod image;
pub mod loss;
pub mod optim;
pub mod ply;
pub mod pose;
mod project;
mod rasterize;
pub mod rasterizer;
pub mod render;

pub use backward::{Gradients, ImageGrads};
pub use camera::{Camera, Intrinsics};
pub use error::{Error, Result};
pub use gaussians::{GaussianCloud, GaussianInit};
pub use image::{DepthImage, Frame, Image, Mask, PixelRect, RgbImage};
pub use pose::{Pose, Twist};
pub use rasterizer::{CpuRasterizer, Rasterizer};
pub use render::{
    Contributors, Render, RenderOptions, RenderStats, ScreenSplat, project_splats, render,
};
