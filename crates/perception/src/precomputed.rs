//! Instance masks computed offline by any segmenter (Mask R-CNN, SAM, OneFormer, as DG-SLAM
//! does), read from a folder — the layout pgslam's synthetic sequences write their ground
//! truth in:
//!
//! ```text
//! DIR/classes.json        {"0": "background", "1": "person", "2": "item", "7": "chair", …}
//! DIR/<timestamp>.png     8- or 16-bit grey, one instance id per pixel (0 = none)
//! ```
//! `classes.json` may also sit one level up (a sequence root with its `masks/` folder, as
//! `cargo xtask synth` writes).
//! `"background"` ids are not instances, `"person"` ids are [`Class::Person`], every other name
//! is a rigid [`Class::Item`]. A mask is found by the frame's timestamp: the file whose stem
//! (seconds) is nearest, within a tolerance.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use splat_core::Image;

use crate::error::{file_error, io_error};
use crate::{Class, Error, Instance, Result};

/// A folder of per-frame instance-id PNGs with their class map.
#[derive(Clone, Debug)]
pub struct PrecomputedMasks {
    dir: PathBuf,
    /// Instance id → class (background ids are absent).
    pub classes: BTreeMap<u16, Class>,
    /// Ids the class map calls background.
    background: BTreeSet<u16>,
    /// (timestamp, file), sorted by timestamp.
    frames: Vec<(f64, PathBuf)>,
}

impl PrecomputedMasks {
    /// Opens `dir`: reads `classes.json` and lists the PNGs.
    ///
    /// # Errors
    /// A missing folder or class map, a class map that is not `{"id": "name"}` with 16-bit
    /// ids, or a PNG whose name is not a timestamp.
    pub fn open(dir: &Path) -> Result<Self> {
        let here = dir.join("classes.json");
        let class_file = match dir.parent().map(|p| p.join("classes.json")) {
            Some(up) if !here.is_file() && up.is_file() => up,
            _ => here,
        };
        let text = std::fs::read_to_string(&class_file).map_err(io_error(&class_file))?;
        let raw: BTreeMap<String, String> = serde_json::from_str(&text).map_err(|e| {
            file_error(&class_file, format!("not a {{\"id\": \"class\"}} map: {e}"))
        })?;
        let (mut classes, mut background) = (BTreeMap::new(), BTreeSet::new());
        for (id, name) in raw {
            let id: u16 = id.parse().map_err(|_| {
                file_error(&class_file, format!("id '{id}' is not a 16-bit integer"))
            })?;
            match name.as_str() {
                "background" => {
                    background.insert(id);
                }
                "person" => {
                    classes.insert(id, Class::Person);
                }
                _ => {
                    classes.insert(id, Class::Item);
                }
            }
        }
        let mut frames = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(io_error(dir))? {
            let path = entry.map_err(io_error(dir))?.path();
            if path.extension().is_none_or(|e| e != "png") {
                continue;
            }
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let t: f64 = stem
                .parse()
                .map_err(|_| file_error(&path, "mask file names must be timestamps (seconds)"))?;
            frames.push((t, path));
        }
        if frames.is_empty() {
            return Err(file_error(dir, "no mask PNGs"));
        }
        frames.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Self {
            dir: dir.to_path_buf(),
            classes,
            background,
            frames,
        })
    }

    /// Number of mask files.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are none (never true for an opened folder).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The instance-id image nearest to `timestamp_s`, within `max_difference_s`.
    ///
    /// # Errors
    /// No mask within the tolerance, or an unreadable PNG.
    pub fn ids(&self, timestamp_s: f64, max_difference_s: f64) -> Result<(PathBuf, Image<u16>)> {
        let i = self.frames.partition_point(|(t, _)| *t < timestamp_s);
        let best = [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|k| self.frames.get(k))
            .min_by(|a, b| {
                (a.0 - timestamp_s)
                    .abs()
                    .total_cmp(&(b.0 - timestamp_s).abs())
            })
            .filter(|(t, _)| (t - timestamp_s).abs() <= max_difference_s)
            .ok_or_else(|| {
                file_error(
                    &self.dir,
                    format!("no mask within {max_difference_s} s of timestamp {timestamp_s}"),
                )
            })?;
        Ok((best.1.clone(), read_ids(&best.1)?))
    }

    /// The instances of the frame at `timestamp_s` (see [`Self::ids`]): one per id present
    /// that the class map does not call background, in id order.
    ///
    /// # Errors
    /// As [`Self::ids`], or an id in the image that the class map does not list.
    pub fn instances(&self, timestamp_s: f64, max_difference_s: f64) -> Result<Vec<Instance>> {
        Ok(self
            .identified(timestamp_s, max_difference_s)?
            .into_iter()
            .map(|(_, i)| i)
            .collect())
    }

    /// [`Self::instances`] with each one's id in the files (stable over the sequence, so
    /// it identifies the same person or item from frame to frame).
    ///
    /// # Errors
    /// As [`Self::instances`].
    pub fn identified(
        &self,
        timestamp_s: f64,
        max_difference_s: f64,
    ) -> Result<Vec<(u16, Instance)>> {
        let (path, ids) = self.ids(timestamp_s, max_difference_s)?;
        let mut present: BTreeMap<u16, Vec<usize>> = BTreeMap::new();
        for (p, id) in ids.as_slice().iter().enumerate() {
            if *id != 0 {
                present.entry(*id).or_default().push(p);
            }
        }
        let mut out = Vec::new();
        for (id, pixels) in present {
            let class = match self.classes.get(&id) {
                Some(c) => *c,
                None if self.background.contains(&id) => continue,
                None => {
                    return Err(file_error(
                        &path,
                        format!(
                            "instance id {id} is not in {}",
                            self.dir.join("classes.json").display()
                        ),
                    ));
                }
            };
            let mut mask = Image::new(ids.width(), ids.height(), false);
            for p in pixels {
                mask.as_mut_slice()[p] = true;
            }
            out.push((
                id,
                Instance {
                    class,
                    mask,
                    score: 1.0,
                },
            ));
        }
        Ok(out)
    }
}

/// An 8- or 16-bit grey PNG as instance ids.
fn read_ids(path: &Path) -> Result<Image<u16>> {
    let img = image::open(path).map_err(|source| crate::Error::Image {
        path: path.to_path_buf(),
        source,
    })?;
    let (w, h) = (img.width(), img.height());
    let data: Vec<u16> = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw().into_iter().map(u16::from).collect(),
        image::DynamicImage::ImageLuma16(g) => g.into_raw(),
        other => {
            return Err(file_error(
                path,
                format!(
                    "instance masks must be 8- or 16-bit grey, not {:?}",
                    other.color()
                ),
            ));
        }
    };
    Image::from_vec(w, h, data).map_err(Error::from)
}
