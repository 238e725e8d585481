//! `--save-masks`: each frame's dynamic pixels and instances, written in the layout
//! `--masks DIR` reads (`perception::PrecomputedMasks`), so a run's masks can be inspected,
//! scored, or fed to another run:
//!
//! ```text
//! DIR/<timestamp>.png   16-bit grey at the processing resolution: 0 static, 1 dynamic without
//!                       an instance (the geometric check), 2 + id for a tracked instance
//! DIR/classes.json      {"0": "background", "1": "unknown", "<2 + id>": "person" | "item"}
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use perception::{Class, Track};
use splat_core::Mask;

use crate::{Error, Result};

/// The value of dynamic pixels that belong to no instance.
const UNKNOWN: u16 = 1;
/// Instance `id` is written as `FIRST_ID + id`.
const FIRST_ID: u32 = 2;

/// Writes one frame's mask and remembers its instances' classes for [`MaskWriter::finish`].
pub(crate) struct MaskWriter {
    dir: PathBuf,
    classes: BTreeMap<u16, Class>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl MaskWriter {
    /// A writer into `dir` (created).
    pub(crate) fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            classes: BTreeMap::new(),
        })
    }

    /// The classes of the instances written so far (for a checkpoint).
    pub(crate) fn classes(&self) -> &BTreeMap<u16, Class> {
        &self.classes
    }

    /// Goes on from a checkpoint's classes.
    pub(crate) fn resume(&mut self, classes: BTreeMap<u16, Class>) {
        self.classes = classes;
    }

    /// Writes `dir/<timestamp>.png`; nothing when no source produced a mask.
    pub(crate) fn write<'a>(
        &mut self,
        timestamp_s: f64,
        dynamic: Option<&Mask>,
        instances: impl Iterator<Item = &'a Track>,
    ) -> Result<()> {
        let Some(dynamic) = dynamic else {
            return Ok(());
        };
        let (w, h) = dynamic.size();
        let mut ids: Vec<u16> = dynamic
            .as_slice()
            .iter()
            .map(|d| if *d { UNKNOWN } else { 0 })
            .collect();
        for t in instances.filter(|t| t.mask.size() == (w, h)) {
            let id = u16::try_from(FIRST_ID + t.id).map_err(|_| {
                Error::Invalid(format!("instance id {} does not fit a 16-bit mask", t.id))
            })?;
            self.classes.insert(id, t.class);
            for (v, m) in ids.iter_mut().zip(t.mask.as_slice()) {
                if *m && *v <= UNKNOWN {
                    *v = id;
                }
            }
        }
        let path = self.dir.join(format!("{timestamp_s:.6}.png"));
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, ids)
            .expect("sized by construction")
            .save(&path)
            .map_err(|e| Error::Io {
                path: path.clone(),
                source: std::io::Error::other(e),
            })
    }

    /// Writes `classes.json` with every instance written.
    pub(crate) fn finish(self) -> Result<()> {
        let mut map = BTreeMap::from([
            ("0".to_string(), "background"),
            (UNKNOWN.to_string(), "unknown"),
        ]);
        for (id, class) in &self.classes {
            let name = match class {
                Class::Person => "person",
                Class::Item => "item",
            };
            map.insert(id.to_string(), name);
        }
        let path = self.dir.join("classes.json");
        let text = serde_json::to_string_pretty(&map).expect("a string map serialises");
        std::fs::write(&path, text + "\n").map_err(io(&path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_core::Image;

    #[test]
    fn saved_masks_read_back_as_precomputed_masks() {
        let dir = std::env::temp_dir().join(format!("pgslam-masks-out-{}", std::process::id()));
        let mut dynamic = Image::new(8, 6, false);
        let mut person = Image::new(8, 6, false);
        for x in 0..3 {
            *dynamic.get_mut(x, 1) = true;
            *person.get_mut(x, 1) = true;
        }
        *dynamic.get_mut(6, 4) = true; // geometric check only
        let track = Track {
            id: 3,
            class: Class::Person,
            mask: person.clone(),
            born: 0,
            missing: 0,
            position: None,
        };
        let mut w = MaskWriter::create(&dir).unwrap();
        w.write(12.5, Some(&dynamic), std::iter::once(&track))
            .unwrap();
        w.write(12.6, None, std::iter::empty()).unwrap();
        w.finish().unwrap();
        let back = perception::PrecomputedMasks::open(&dir).unwrap();
        let instances = back.instances(12.5, 1e-3).unwrap();
        let p = instances.iter().find(|i| i.class == Class::Person).unwrap();
        assert_eq!(p.mask, person);
        let unknown = instances.iter().find(|i| i.class == Class::Item).unwrap();
        assert_eq!(perception::area(&unknown.mask), 1);
        assert!(*unknown.mask.get(6, 4));
        assert!(
            back.instances(12.6, 1e-3).is_err(),
            "no file for a frame without masks"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
