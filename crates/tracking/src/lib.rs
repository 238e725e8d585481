//! Camera localisation for pgslam: constant-velocity initialisation and the two-stage photometric/depth pose optimisation (§VI).
//!
//! Status: not built yet (issue: static GS-SLAM). Scope: stage 1 against the background (eq. 13),
//! stage 2 with the foreground (eq. 14), and the optical-flow geometric constraint (eq. 15–17), through
//! splat-core's pose gradient, coarse-to-fine over an image pyramid.
