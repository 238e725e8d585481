//! The frame source abstraction every run reads from.

use splat_core::Frame;

use crate::{Error, Sequence, Trajectory};

/// Frames in time order, loaded on demand, with a reference trajectory when one exists.
///
/// Dataset folders ([`Sequence`]) implement it here; synthetic scenes, recordings and live
/// cameras implement it in their own crates, so one run loop serves them all.
pub trait FrameSource {
    /// What a failed load reports.
    type Error: std::error::Error + Send + Sync + 'static;

    /// A name for logs and summaries (e.g. the sequence folder's name).
    fn name(&self) -> String;

    /// Number of frames.
    fn len(&self) -> usize;

    /// Whether the source has no frame.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Loads frame `index` (`< len()`).
    ///
    /// # Errors
    /// Whatever the source cannot read or make, naming the file where there is one.
    fn frame(&self, index: usize) -> Result<Frame, Self::Error>;

    /// The reference `world_from_camera` trajectory, if the source has one.
    fn groundtruth(&self) -> Option<&Trajectory>;
}

impl FrameSource for Sequence {
    type Error = Error;

    fn name(&self) -> String {
        self.name.clone()
    }

    fn len(&self) -> usize {
        self.entries.len()
    }

    fn frame(&self, index: usize) -> Result<Frame, Error> {
        Sequence::frame(self, index)
    }

    fn groundtruth(&self) -> Option<&Trajectory> {
        self.groundtruth.as_ref()
    }
}
