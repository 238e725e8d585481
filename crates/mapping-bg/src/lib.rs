//! Static-background mapping for pgslam: local maps, new-observation densification and
//! multi-view optimisation (§V-A).
//!
//! # Concepts
//! - **Local map** ([`LocalMap`]): keyframes and the Gaussians they observed, in the world
//!   frame. A new local map starts when the camera has moved far from the current map's first
//!   keyframe ([`LocalMap::needs_new_map`]).
//! - **New observation mask** ([`LocalMap::new_observation_mask`], §V-A2): pixels the map does
//!   not explain yet (rendered alpha low, or the observed surface clearly in front of the
//!   rendered one); Gaussians are added there.
//! - **Multi-view optimisation** (eq. 11): the local map is optimised over its keyframes with
//!   λ_P·L_P + λ_D·L_D through splat-core's renderer, with pruning and a scale regulariser.
//!
//! ```text
//! keyframe + pose ─ new_observation_mask ─ add Gaussians ─ optimise over keyframes (eq. 11) ─ prune
//! ```
//!
//! - **Neighbouring local maps** (§V-B, eq. 12): [`align_neighbours`] refines the correction
//!   ΔT_{n,n+1} by point-to-plane ICP on centres alternating with appearance.
//! - **Loop closure** ([`detect_loop`]): a finished map overlapping an older, non-neighbouring
//!   map is aligned to it the same way, and the correction is spread over the maps in between
//!   by a pose graph on their anchors ([`distribute_correction`]).
//! - **Background map** ([`BackgroundMap`]): the local maps of a run, where each began, and the
//!   [`Correction`]s that alignment and loop closure make to the trajectory.
//! - **Ghosts** ([`ghosts`]): Gaussians of something that moved away (a person who stood
//!   still and got mapped) float in free space in front of what the dynamic pixels now see,
//!   and are removed.
//! - **Densification policy** ([`densify`]): where Gaussians are added and which are pruned,
//!   apart from any map, so the foreground maps reuse it.

mod align;
mod background;
mod config;
pub mod densify;
mod ghosts;
mod local_map;
mod loop_closure;
mod observation;

pub use align::{
    Directions, MapAlignConfig, align_neighbours, delta_gradient, plane_normal, transform_cloud,
};
pub use background::{BackgroundMap, Correction};
pub use config::MappingConfig;
pub use densify::DensifyConfig;
pub use ghosts::{GhostConfig, ghosts};
pub use local_map::{Keyframe, LocalMap};
pub use loop_closure::{
    LoopClosure, LoopClosureConfig, detect_loop, distribute_correction, local_map_fit,
    local_map_overlap,
};
pub use observation::Observation;
