//! Evaluation for pgslam: dataset readers (TUM, Bonn, NeuMan), trajectories, evo-exact ATE/RPE.
//!
//! Status: not built yet (issue: eval). Scope: streaming readers for TUM RGB-D, Bonn RGB-D Dynamic,
//! NeuMan and TUM-layout folders; TUM trajectory files; timestamp association; Horn/Umeyama alignment;
//! ATE and RPE statistics equal to evo's; synthetic sequences with ground truth.
