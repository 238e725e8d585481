//! PG-SLAM: photo-realistic, geometry-aware RGB-D SLAM of dynamic scenes with Gaussian splatting.
//!
//! Status: the facade is not built yet (issue: static GS-SLAM). Scope: a thin `Pipeline` that wires
//! a dataset through tracking, background and foreground mapping into a trajectory, a Gaussian map and
//! a summary, plus the `pgslam` binary.
