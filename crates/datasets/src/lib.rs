//! Datasets for pgslam: sequence readers that stream splat-core [`Frame`]s (one frame in memory
//! at a time), camera models, the one colour and one depth image reader of the workspace, TUM
//! trajectories and timestamp association.
//!
//! # Concepts
//! - **Sequence** ([`Sequence`]): a dataset folder opened once; frames load on demand.
//! - **Frame source** ([`FrameSource`]): anything that yields frames in order with an optional
//!   ground truth — a [`Sequence`], a synthetic scene, later recordings and live cameras.
//! - **Trajectory** ([`Trajectory`]): timestamped `world_from_camera` poses in TUM format.
//! - **Association** ([`associate`]): pairing of two timestamp lists, as TUM's `associate.py`
//!   or evo do; colour–depth pairing and the metrics in `eval` share it.
//!
//! | kind | layout | camera | depth |
//! |---|---|---|---|
//! | [`DatasetKind::Tum`] | `rgb.txt`, `depth.txt`, `groundtruth.txt` | from the name (freiburg1/2/3) | 16-bit PNG, 5000 = 1 m |
//! | [`DatasetKind::Bonn`] | TUM layout | Bonn's calibration | 16-bit PNG, 5000 = 1 m |
//! | [`DatasetKind::NeuMan`] | `images/`, `sparse/{cameras,images}.txt`, `depth_maps/` | COLMAP | COLMAP `*.geometric.bin` (reconstruction units) |
//! | [`DatasetKind::Folder`] | TUM layout + `camera.toml` | the camera file | 16-bit PNG, `depth_scale` per metre |
//! | `Ros2Recording` (feature `ros2`) | a ROS 2 MCAP recording (`ros2 bag record`) | `CameraInfo` or a camera file | `Image` `16UC1` mm or `32FC1` m |
//!
//! Colour and depth are paired as TUM's `associate.py` does (one-to-one, greedy, within
//! [`OpenOptions::max_difference_s`]); each frame carries the colour timestamp, and colour
//! frames without a depth partner are dropped (counted in [`Sequence::unpaired_rgb`]).
//! A camera file overrides the built-in calibration of any kind. Images are used as stored
//! unless [`OpenOptions::undistort`] is set and the camera has distortion (TUM fr1/fr2, Bonn,
//! OPENCV COLMAP cameras); then colour is resampled bilinearly and depth by nearest neighbour.
//! A camera file's `depth_distortion` and `vignetting` correct each raw depth and colour image
//! before that ([`DepthCorrection`], [`Vignetting`]).
//!
//! Ground truth is used as provided: TUM's and Bonn's `groundtruth.txt` (Bonn's, as the
//! dynamic-SLAM papers evaluate it, without re-registration to the camera), and for NeuMan the
//! COLMAP poses (`world_from_camera`, reconstruction units, frame index / 30 s as timestamps,
//! since NeuMan has none). NeuMan human reference positions are read from `humans.txt` (TUM
//! format, root joint) where present; NeuMan ships them as SMPL pickles that must be converted
//! beforehand.

mod associate;
mod camera;
#[cfg(feature = "ros2")]
mod cdr;
mod colmap;
mod error;
mod images;
mod radial;
#[cfg(feature = "ros2")]
mod ros2;
mod sequence;
mod source;
mod trajectory;
mod tum;

pub use associate::{Association, associate};
pub use camera::CameraModel;
pub use error::{Error, Result};
pub use images::{read_depth, read_rgb};
pub use radial::{DepthCorrection, Vignetting};
#[cfg(feature = "ros2")]
pub use ros2::{Ros2Options, Ros2Recording};
pub use sequence::{DatasetKind, FrameEntry, OpenOptions, Sequence};
pub use source::FrameSource;
pub use trajectory::{TUM_HEADER, Trajectory, tum_line};
pub use tum::{bonn_camera, tum_camera};

#[cfg(test)]
mod tests;
