//! SMPL-compatible articulated body models for pgslam: official SMPL files and a licence-free open body, LBS, pose fitting, Gaussians on facets.
//!
//! Status: not built yet (issue: smpl). Scope: `BodyModel` (template, blend shapes, joint regressor,
//! skinning weights, kinematic tree) loaded from SMPL `.npz` files; linear blend skinning; the pose
//! variation ΔΘ of eq. 5; a procedurally generated `OpenBody` with SMPL's 24-joint tree; fitting of
//! pose and root to 3D keypoints and depth; Gaussians bound to mesh facets (§IV-A1).
