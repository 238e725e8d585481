//! SMPL-compatible articulated body models for pgslam: official SMPL files and a licence-free
//! open body, LBS, pose fitting, Gaussians on facets.
//!
//! PG-SLAM represents each human as Gaussians attached to an SMPL mesh (§IV-A): placed on the
//! facets, driven by the 24-joint pose Θ, put in the camera frame by the root joint at a real
//! scale fixed from depth, and deformed by an MLP fed with the pose variation ΔΘ (eq. 5).
//!
//! # Concepts
//! - [`BodyModel`]: SMPL's parameterisation — template, shape and pose blend shapes, joint
//!   regressor, skinning weights, kinematic tree, faces. [`BodyModel::load_npz`] reads the
//!   official SMPL files converted by `models/convert_smpl_pkl.py`.
//! - [`BodyModel::pose`]: linear blend skinning exactly as in SMPL ([`BodyPose`] → [`Posed`]).
//! - [`open_body`]: a licence-free body with SMPL's tree for when the SMPL files are absent
//!   (not SMPL; see its docs).
//! - [`rotation::pose_delta`]: ΔΘ_{t,t+1} of eq. 5.
//! - [`fit::fit`]: Θ, root and optionally β from 3-D keypoints and/or a depth point cloud
//!   (Levenberg–Marquardt with pose prior and temporal smoothness).
//! - [`gaussians_on_facets`] / [`follow_mesh`]: Gaussians bound to the mesh (§IV-A1).
//! - `regressor::SmplRegressor` (feature `onnx`): ReFit/HMR-like regressors behind a
//!   documented ONNX contract.
//! - [`scale::real_scale`]: the real-scale rule ‖r‖ / ‖t_root‖ (§IV-A1).
//!
//! ```
//! use smpl::{BodyPose, SMPL_PARENTS};
//! let pose = BodyPose::rest(SMPL_PARENTS.len());
//! assert_eq!(pose.body_pose.len(), 23);
//! ```

mod error;
mod facets;
pub mod fit;
mod jacobian;
pub mod landmarks;
mod lbs;
mod model;
mod nearest;
pub mod npy;
pub mod obj;
mod open_body;
#[cfg(feature = "onnx")]
pub mod regressor;
pub mod rotation;
pub mod scale;

pub use error::{Error, Result};
pub use facets::{FacetBinding, FacetOptions, follow_mesh, gaussians_on_facets};
pub use lbs::{BodyPose, Posed};
pub use model::{BodyModel, SMPL_JOINT_NAMES, SMPL_PARENTS};
pub use open_body::open_body;
