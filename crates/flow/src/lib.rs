//! Dense optical flow for pgslam: a pure-Rust DIS-class method, a RAFT ONNX contract, `.flo`
//! I/O and consistency masks.
//!
//! PG-SLAM uses observed flow for rigid-item motion (2-D matches lifted to 3-D by depth, §IV-B2),
//! for the geometric constraint of camera tracking (eq. 15–17) and for foreground association.
//! The paper uses RAFT; the default here is [`Dis`], a classical method that runs on CPUs.
//!
//! # Concepts
//! - [`OpticalFlow`]: anything that maps two images to a [`FlowField`] (u, v and a confidence
//!   per pixel of the first image).
//! - [`Dis`] (Kroeger et al., ECCV 2016): coarse-to-fine patch inverse search, densification,
//!   variational refinement; [`Preset`]s trade speed for accuracy.
//! - [`forward_backward`]: flows both ways; pixels whose round trip does not return are
//!   marked with confidence 0 (occlusions, mismatches).
//! - `raft::OnnxFlow` (feature `onnx`): RAFT or any network exported to the documented ONNX
//!   contract, run by ONNX Runtime loaded at run time.
//!
//! ```
//! use flow::{Dis, OpticalFlow, Preset};
//! use splat_core::RgbImage;
//! let a = RgbImage::from_vec(64, 48, (0..64 * 48).map(|i| {
//!     let (x, y) = ((i % 64) as f32, (i / 64) as f32);
//!     let v = 0.5 + 0.4 * (x * 0.3).sin() * (y * 0.2).cos();
//!     [v, v, v]
//! }).collect()).unwrap();
//! let f = Dis::new(Preset::Medium).flow(&a, &a).unwrap();
//! assert!(f.get(32, 24)[0].abs() < 0.1);
//! ```

mod consistency;
mod dis;
mod error;
mod field;
pub mod flo;
mod plane;
#[cfg(feature = "onnx")]
pub mod raft;
pub mod viz;

pub use consistency::{ConsistencyConfig, forward_backward, mark_inconsistent};
pub use dis::{Dis, DisConfig, Preset, VariationalConfig};
pub use error::{Error, Result};
pub use field::FlowField;

use splat_core::RgbImage;

/// A dense optical-flow method.
pub trait OpticalFlow {
    /// The flow from `a` to `b` (same size), defined at every pixel of `a`.
    ///
    /// # Errors
    /// Mismatched sizes, inputs the method cannot handle, or a model failure.
    fn flow(&self, a: &RgbImage, b: &RgbImage) -> Result<FlowField>;
}

/// The two inputs of a flow method must have one size.
fn same_size(a: &RgbImage, b: &RgbImage) -> Result<()> {
    if a.size() == b.size() {
        Ok(())
    } else {
        Err(Error::Size(format!(
            "images {:?} and {:?}",
            a.size(),
            b.size()
        )))
    }
}
