//! Static-background mapping for pgslam: local maps, new-observation densification, local-map alignment and loop closure (§V).
//!
//! Status: not built yet (issue: static GS-SLAM). Scope: `LocalMap` (keyframes + Gaussians),
//! initialisation from a back-projected frame, `new_observation_mask` densification, multi-view
//! optimisation (eq. 11), and ICP + appearance alignment between neighbouring local maps (eq. 12).
