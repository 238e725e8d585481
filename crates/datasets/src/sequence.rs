//! Opening a sequence folder (TUM, Bonn, NeuMan, TUM layout + `camera.toml`) and loading its
//! frames on demand.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use splat_core::Frame;

use crate::camera::{self, CameraModel};
use crate::tum::{self, bonn_camera, tum_camera};
use crate::{Association, Error, Result, Trajectory, associate, colmap, images};

/// Which layout and calibration a sequence folder has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatasetKind {
    /// Decide from the folder: `sparse/` → NeuMan, `camera.toml` → Folder, a name containing
    /// `bonn` → Bonn, otherwise TUM.
    Auto,
    /// TUM RGB-D.
    Tum,
    /// Bonn RGB-D Dynamic.
    Bonn,
    /// NeuMan.
    NeuMan,
    /// A TUM-layout folder with a `camera.toml` (users' own recordings).
    Folder,
}

/// How to open a sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenOptions {
    /// Layout and calibration.
    pub kind: DatasetKind,
    /// A camera file that overrides the built-in calibration.
    pub camera_file: Option<PathBuf>,
    /// Colour–depth pairing tolerance, seconds (TUM's default 0.02).
    pub max_difference_s: f64,
    /// Remove lens distortion from the images.
    pub undistort: bool,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self {
            kind: DatasetKind::Auto,
            camera_file: None,
            max_difference_s: 0.02,
            undistort: false,
        }
    }
}

/// Where one frame's data is.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameEntry {
    /// Colour timestamp, seconds.
    pub timestamp_s: f64,
    /// Colour image.
    pub rgb: PathBuf,
    /// Depth image.
    pub depth: PathBuf,
    /// Precomputed person mask shipped with the dataset (NeuMan `segmentations/`), if present.
    pub mask: Option<PathBuf>,
    /// Where the frame is listed (`rgb.txt` line 12, depth `depth.txt` line 11), which a
    /// frame's load error names; `None` for layouts without list files.
    pub listed_at: Option<String>,
}

/// An opened sequence: its camera, frame list and references; frames load on demand.
#[derive(Debug)]
pub struct Sequence {
    /// Folder name.
    pub name: String,
    /// The sequence folder.
    pub root: PathBuf,
    /// Which kind it was opened as.
    pub kind: DatasetKind,
    /// Camera model of the raw images.
    pub camera: CameraModel,
    /// Whether frames are undistorted on load.
    pub undistort: bool,
    /// Frames in time order.
    pub entries: Vec<FrameEntry>,
    /// Colour frames dropped for want of a depth partner.
    pub unpaired_rgb: usize,
    /// Reference camera trajectory, when the dataset has one.
    pub groundtruth: Option<Trajectory>,
    /// Reference human root trajectory (NeuMan `humans.txt`), when present.
    pub human_reference: Option<Trajectory>,
    undistort_map: OnceLock<Option<Vec<[f32; 2]>>>,
    depth_correction: OnceLock<Option<crate::DepthCorrection>>,
    vignetting: OnceLock<Option<crate::Vignetting>>,
}

fn missing(path: &Path, what: &str) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::NotFound, format!("{what} not found")),
    }
}

fn optional_trajectory(path: &Path) -> Result<Option<Trajectory>> {
    if path.is_file() {
        Trajectory::read_tum(path).map(Some)
    } else {
        Ok(None)
    }
}

impl Sequence {
    /// Opens the sequence in `root`.
    ///
    /// # Errors
    /// [`Error::Io`] for a missing folder or list file, [`Error::Parse`] naming the file and
    /// line of malformed lists, trajectories or camera files, and when no colour frame pairs
    /// with a depth frame.
    pub fn open(root: &Path, opts: &OpenOptions) -> Result<Self> {
        if root.is_file() {
            return Err(Error::Io {
                path: root.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotADirectory,
                    "is a file, not a sequence folder (give the folder that holds rgb.txt and depth.txt)",
                ),
            });
        }
        if !root.is_dir() {
            return Err(missing(root, "sequence folder"));
        }
        let name = root.file_name().map_or_else(
            || root.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let kind = match opts.kind {
            DatasetKind::Auto if root.join("sparse").is_dir() => DatasetKind::NeuMan,
            DatasetKind::Auto if root.join("camera.toml").is_file() => DatasetKind::Folder,
            DatasetKind::Auto if name.to_ascii_lowercase().contains("bonn") => DatasetKind::Bonn,
            DatasetKind::Auto => DatasetKind::Tum,
            k => k,
        };
        let mut seq = match kind {
            DatasetKind::NeuMan => Self::open_neuman(root, &name)?,
            _ => Self::open_tum_layout(root, &name, kind, opts)?,
        };
        if let Some(file) = &opts.camera_file {
            let cam = CameraModel::read(file)?;
            // A camera file for a NeuMan folder keeps the COLMAP depth units.
            seq.camera = if kind == DatasetKind::NeuMan {
                CameraModel {
                    depth_scale: 1.0,
                    ..cam
                }
            } else {
                cam
            };
        }
        seq.undistort = opts.undistort;
        Ok(seq)
    }

    fn open_tum_layout(
        root: &Path,
        name: &str,
        kind: DatasetKind,
        opts: &OpenOptions,
    ) -> Result<Self> {
        let camera = match kind {
            DatasetKind::Bonn => bonn_camera(),
            DatasetKind::Folder => {
                let file = opts
                    .camera_file
                    .clone()
                    .unwrap_or_else(|| root.join("camera.toml"));
                CameraModel::read(&file)?
            }
            _ => match (tum_camera(name), &opts.camera_file) {
                (Some(c), _) => c,
                // Overridden by the camera file in `open`; any valid model will do until then.
                (None, Some(file)) => CameraModel::read(file)?,
                (None, None) => {
                    return Err(Error::Parse {
                        path: root.to_path_buf(),
                        line: 0,
                        reason: "cannot tell the TUM camera (freiburg1/2/3) from the folder name; \
                                 put a camera.toml in the folder or name one with \
                                 OpenOptions::camera_file (`pgslam run --camera FILE`)"
                            .into(),
                    });
                }
            },
        };
        let rgb = tum::read_list(&root.join("rgb.txt"))?;
        let depth = tum::read_list(&root.join("depth.txt"))?;
        let rgb_t: Vec<f64> = rgb.iter().map(|e| e.timestamp_s).collect();
        let depth_t: Vec<f64> = depth.iter().map(|e| e.timestamp_s).collect();
        let pairs = associate(
            &rgb_t,
            &depth_t,
            opts.max_difference_s,
            0.0,
            Association::Tum,
        );
        if pairs.is_empty() {
            return Err(Error::Parse {
                path: root.join("depth.txt"),
                line: 0,
                reason: format!(
                    "no depth timestamp within {} s of any rgb.txt timestamp",
                    opts.max_difference_s
                ),
            });
        }
        let entries = pairs
            .iter()
            .map(|&(i, j)| FrameEntry {
                timestamp_s: rgb[i].timestamp_s,
                rgb: root.join(&rgb[i].file),
                depth: root.join(&depth[j].file),
                mask: None,
                listed_at: Some(format!(
                    "rgb.txt line {}, depth.txt line {}",
                    rgb[i].line, depth[j].line
                )),
            })
            .collect();
        Ok(Self {
            name: name.to_string(),
            root: root.to_path_buf(),
            kind,
            camera,
            undistort: false,
            entries,
            unpaired_rgb: rgb.len() - pairs.len(),
            groundtruth: optional_trajectory(&root.join("groundtruth.txt"))?,
            human_reference: None,
            undistort_map: OnceLock::new(),
            depth_correction: OnceLock::new(),
            vignetting: OnceLock::new(),
        })
    }

    fn open_neuman(root: &Path, name: &str) -> Result<Self> {
        let camera = colmap::read_camera(&root.join("sparse/cameras.txt"))?;
        let images = colmap::read_images(&root.join("sparse/images.txt"))?;
        let mut gt = Trajectory::default();
        let mut entries = Vec::new();
        for (i, (file, pose)) in images.iter().enumerate() {
            let t = i as f64 / 30.0;
            gt.push(t, *pose);
            entries.push(FrameEntry {
                timestamp_s: t,
                rgb: root.join("images").join(file),
                depth: root
                    .join("depth_maps")
                    .join(format!("{file}.geometric.bin")),
                mask: [format!("{file}.npy"), file.clone()]
                    .iter()
                    .map(|m| root.join("segmentations").join(m))
                    .find(|m| m.is_file()),
                listed_at: Some(format!("sparse/images.txt image {}", i + 1)),
            });
        }
        Ok(Self {
            name: name.to_string(),
            root: root.to_path_buf(),
            kind: DatasetKind::NeuMan,
            camera,
            undistort: false,
            entries,
            unpaired_rgb: 0,
            groundtruth: Some(gt),
            human_reference: optional_trajectory(&root.join("humans.txt"))?,
            undistort_map: OnceLock::new(),
            depth_correction: OnceLock::new(),
            vignetting: OnceLock::new(),
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the sequence has no frame.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Loads frame `i` (colour in [0, 1], depth in metres or reconstruction units, 0 = invalid).
    ///
    /// # Errors
    /// [`Error::Io`] for a missing image, [`Error::Parse`] for an undecodable image, a depth
    /// image that is not 16-bit, or an image whose size differs from the camera's; wrapped in
    /// [`Error::Frame`], which names the list lines, where the layout has list files.
    ///
    /// # Panics
    /// If `i >= self.len()`.
    pub fn frame(&self, i: usize) -> Result<Frame> {
        let e = &self.entries[i];
        self.load(e).map_err(|error| match &e.listed_at {
            Some(listed_at) => Error::Frame {
                listed_at: listed_at.clone(),
                error: Box::new(error),
            },
            None => error,
        })
    }

    fn load(&self, e: &FrameEntry) -> Result<Frame> {
        let k = self.camera.intrinsics;
        let size = (k.width, k.height);
        let mut rgb = images::load_rgb(&e.rgb, size)?;
        let mut depth = if self.kind == DatasetKind::NeuMan {
            colmap::read_depth_bin(&e.depth, size)?
        } else {
            images::load_depth(&e.depth, size, self.camera.depth_scale)?
        };
        // The corrections are properties of the raw sensor images, so they come before any
        // undistortion moves the pixels.
        if let Some(c) = self
            .depth_correction
            .get_or_init(|| self.camera.depth_correction())
        {
            c.apply(&mut depth);
        }
        if let Some(v) = self
            .vignetting
            .get_or_init(|| self.camera.vignetting_correction())
        {
            v.apply(&mut rgb);
        }
        if self.undistort
            && let Some(map) = self
                .undistort_map
                .get_or_init(|| self.camera.undistort_map())
        {
            rgb = camera::remap_rgb(&rgb, map);
            depth = camera::remap_depth(&depth, map);
        }
        Frame::try_new(e.timestamp_s, rgb, depth, k).map_err(|err| Error::Parse {
            path: e.rgb.clone(),
            line: 0,
            reason: err.to_string(),
        })
    }

    /// All frames in order, loaded one at a time.
    pub fn frames(&self) -> impl Iterator<Item = Result<Frame>> + '_ {
        (0..self.len()).map(|i| self.frame(i))
    }
}
