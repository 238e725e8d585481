//! Rigid items (§IV-B): their motion from flow + depth + SVD (eq. 9's ΔM), the photometric
//! refinement over two views (eq. 9–10), densification of new surface, and the run's set of
//! items.

mod anchors;
mod coverage;
mod icp;
mod item;
mod items;
mod matches;
mod motion;
#[cfg(test)]
mod test_scene;

pub use icp::IcpConfig;
pub use item::{ItemConfig, ItemMap, Views};
pub use items::{ItemEvidence, ItemUpdate, Items};
pub use matches::flow_matches;
pub use motion::{MotionEstimate, RansacConfig, estimate_motion};
