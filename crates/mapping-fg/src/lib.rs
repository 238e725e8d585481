//! Dynamic-foreground mapping for pgslam (§IV).
//!
//! Built: **rigid items** ([`rigid`], §IV-B, eq. 9–10). Each moving item is an [`ItemMap`]:
//! Gaussians in the item's own frame and a `world_from_item` pose per frame. Its pose comes
//! from optical flow + depth as 3-D–3-D matches and an SVD fit inside RANSAC
//! ([`estimate_motion`]); the matches are item-frame points followed by the flow (anchors),
//! so depth noise does not accumulate frame after frame. A point-to-plane ICP of the item's
//! Gaussians against each frame's depth ([`IcpConfig`]) then holds the pose to the item's
//! shape where the flow's error would carry it away. A photometric refinement of the pose
//! against the item's Gaussians exists ([`ItemConfig::refine_pose`], off: measured biased by
//! 3–6 mm); the item's appearance is refined over the two views t and t+1 with the centres
//! frozen (eq. 10). New surface is added where the item's new-observation mask says so. An
//! item that stops moving stays an item (its pixels stay dynamic); no item ever joins the
//! background, since a resting item may move again. [`Items`] holds a run's items, decides
//! which instance mask belongs to which, and begins items only from instances that move.
//!
//! **Humans** ([`human`], §IV-A, eq. 4–8): each person is a [`HumanMap`], Gaussians bound to
//! a body model fitted to the person's depth every frame, deformed by the network D on top
//! of skinning, their shared attributes and the root refined over the two views t and t+1.

pub mod human;
pub mod rigid;
mod window;

pub use human::{
    DeformationMlp, HumanConfig, HumanMap, HumanState, HumanUpdate, Humans, MlpConfig, PersonView,
};
pub use rigid::{
    IcpConfig, ItemConfig, ItemEvidence, ItemMap, ItemUpdate, Items, MotionEstimate, RansacConfig,
    Views, estimate_motion, flow_matches,
};

/// What can go wrong in the foreground maps.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A render error.
    #[error(transparent)]
    Render(#[from] splat_core::Error),
    /// Inputs that do not fit together (sizes, non-finite poses).
    #[error("{0}")]
    Input(String),
    /// The body model could not be posed or fitted (a human's map).
    #[error("body model: {0}")]
    Body(#[from] smpl::Error),
    /// Too few or degenerate matches for a motion.
    #[error("{0}")]
    Degenerate(String),
}

/// This crate's result.
pub type Result<T> = std::result::Result<T, Error>;
