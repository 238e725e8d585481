//! Dynamic-foreground mapping for pgslam: non-rigid humans on a body model with a deformation MLP, and rigid items (§IV).
//!
//! Status: not built yet. Scope: human Gaussians initialised on the re-scaled body mesh (eq. 4),
//! deformed by an MLP driven by the pose variation (eq. 6–8); rigid items moved by transforms from
//! flow + depth + SVD and refined photometrically (eq. 9–10); new-observation densification (§IV-B3).
