//! Person masks, body landmarks and rigid-item motion segmentation for pgslam.
//!
//! Status: not built yet (issue: perception). Scope: instance masks of people (MediaPipe selfie
//! segmentation refined with depth), BlazePose body landmarks, motion segmentation of rigid items from
//! flow disagreement, precomputed instance masks from disk, and instance association over time.
