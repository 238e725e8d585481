//! Offline optical flow for the rigid items (`pgslam run --flow DIR`): `.flo` files named by
//! the first frame's timestamp, as the synthetic sequences write them (`flow/<t>.flo`, forward
//! flow t → t+1, with `<t>_occ.png`, 255 where the pixel is occluded or leaves the image).

use std::path::{Path, PathBuf};

use flow::FlowField;

use crate::{Error, Result};

/// A folder of forward flows.
#[derive(Clone, Debug)]
pub struct PrecomputedFlow {
    dir: PathBuf,
}

impl PrecomputedFlow {
    /// The flows in `dir`.
    ///
    /// # Errors
    /// [`Error::Invalid`] when `dir` is not a folder.
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(Error::Invalid(format!(
                "{}: not a folder of .flo files",
                dir.display()
            )));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    /// The flow from the frame at `timestamp_s` to the next one, resized to `size`; the
    /// pixels its occlusion mask marks (when there is one) get confidence 0, as a failed
    /// forward–backward check.
    ///
    /// # Errors
    /// A missing or corrupt `.flo` or occlusion file, named.
    pub fn flow(&self, timestamp_s: f64, (w, h): (u32, u32)) -> Result<FlowField> {
        let path = self.dir.join(format!("{timestamp_s:.6}.flo"));
        let mut field = flow::flo::read_flo(&path)?;
        let occ = self.dir.join(format!("{timestamp_s:.6}_occ.png"));
        if occ.exists() {
            let img = image::open(&occ)
                .map_err(|e| Error::Invalid(format!("{}: {e}", occ.display())))?
                .to_luma8();
            if img.dimensions() != (field.width(), field.height()) {
                return Err(Error::Invalid(format!(
                    "{}: {}×{}, its flow {}×{}",
                    occ.display(),
                    img.width(),
                    img.height(),
                    field.width(),
                    field.height()
                )));
            }
            for (c, p) in field.confidences_mut().iter_mut().zip(img.pixels()) {
                if p.0[0] > 127 {
                    *c = 0.0;
                }
            }
        }
        Ok(if (field.width(), field.height()) == (w, h) {
            field
        } else {
            field.resized(w, h)
        })
    }
}
