//! Dense optical flow for pgslam: a pure-Rust DIS-class method, a RAFT ONNX contract, .flo I/O and consistency masks.
//!
//! Status: not built yet (issue: flow). Scope: the `OpticalFlow` trait and `FlowField`; a
//! coarse-to-fine inverse-compositional patch search with densification and variational refinement
//! (Kroeger et al., ECCV 2016); forward-backward consistency masks; Middlebury `.flo` files; RAFT
//! through ONNX Runtime. Observed flow feeds eq. 9 (rigid items) and eq. 15–17 (tracking).
