//! What the background sees of a frame: the frame with its dynamic pixels taken out.

use splat_core::{Frame, Mask};

/// A frame as background mapping uses it: where `static_mask` is false (people, moving items)
/// the depth is invalid, so no Gaussian is created or compared there, and the photometric
/// terms skip those pixels too.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The frame, depth zeroed on dynamic pixels.
    pub frame: Frame,
    /// Static pixels; `None`: all of them.
    pub static_mask: Option<Mask>,
}

impl Observation {
    /// `frame` with the pixels outside `static_mask` taken out.
    ///
    /// # Panics
    /// If the mask is not the frame's size.
    pub fn masked(mut frame: Frame, static_mask: Mask) -> Self {
        assert_eq!(
            frame.depth.size(),
            static_mask.size(),
            "mask of the frame's size"
        );
        for (d, &s) in frame
            .depth
            .as_mut_slice()
            .iter_mut()
            .zip(static_mask.as_slice())
        {
            if !s {
                *d = 0.0;
            }
        }
        Self {
            frame,
            static_mask: Some(static_mask),
        }
    }
}

impl From<Frame> for Observation {
    /// A frame whose every pixel is static.
    fn from(frame: Frame) -> Self {
        Self {
            frame,
            static_mask: None,
        }
    }
}
