//! The TUM RGB-D layout (`rgb.txt`, `depth.txt`, `groundtruth.txt`), shared by TUM, Bonn and
//! users' own recordings, and the calibrations of the TUM and Bonn sensors.

use std::path::{Path, PathBuf};

use splat_core::Intrinsics;

use crate::CameraModel;
use crate::{Error, Result};

/// One line of `rgb.txt` / `depth.txt`: timestamp and file (relative to the sequence).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ListEntry {
    pub timestamp_s: f64,
    pub file: PathBuf,
    /// 1-based line in the list file.
    pub line: usize,
}

/// Parses a TUM image list: `timestamp filename` per line, `#` comments, CRLF tolerated,
/// strictly increasing timestamps.
pub(crate) fn read_list(path: &Path) -> Result<Vec<ListEntry>> {
    let text = crate::error::read_text(path)?;
    let mut out: Vec<ListEntry> = Vec::new();
    for (n, line) in crate::error::data_lines(&text) {
        let bad = |reason: String| Error::Parse {
            path: path.to_path_buf(),
            line: n,
            reason,
        };
        let mut words = line.split_whitespace();
        let (Some(t), Some(file), None) = (words.next(), words.next(), words.next()) else {
            return Err(bad(format!(
                "expected 'timestamp filename', found '{line}'"
            )));
        };
        let timestamp_s: f64 = t
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| bad(format!("'{t}' is not a finite timestamp")))?;
        if let Some(prev) = out.last()
            && timestamp_s <= prev.timestamp_s
        {
            return Err(bad(format!(
                "timestamp {timestamp_s} does not increase (previous {})",
                prev.timestamp_s
            )));
        }
        out.push(ListEntry {
            timestamp_s,
            file: PathBuf::from(file),
            line: n,
        });
    }
    if out.is_empty() {
        return Err(Error::Parse {
            path: path.to_path_buf(),
            line: 0,
            reason: "no entries".into(),
        });
    }
    Ok(out)
}

fn model(k: [f32; 4], distortion: Option<[f64; 5]>) -> CameraModel {
    CameraModel {
        intrinsics: Intrinsics::try_new(k[0], k[1], k[2], k[3], 640, 480)
            .expect("published calibration is valid"),
        distortion,
        depth_scale: 5000.0,
        depth_distortion: None,
        vignetting: None,
    }
}

// Calibrations are written as published, though intrinsics are stored in f32.
#[allow(clippy::excessive_precision)]
/// The TUM calibration for a sequence name (`freiburg1|2|3`, or `fr1|2|3`), 640×480, 5000/m.
/// freiburg1/2 carry their published distortion; freiburg3 images are already undistorted.
pub fn tum_camera(sequence_name: &str) -> Option<CameraModel> {
    let n = sequence_name.to_ascii_lowercase();
    let has = |k: &str| n.contains(&format!("freiburg{k}")) || n.contains(&format!("fr{k}"));
    if has("1") {
        Some(model(
            [517.306408, 516.469215, 318.643040, 255.313989],
            Some([0.262383, -0.953104, -0.005358, 0.002628, 1.163314]),
        ))
    } else if has("2") {
        Some(model(
            [520.908620, 521.007327, 325.141442, 249.701764],
            Some([0.231222, -0.784899, -0.003257, -0.000105, 0.917205]),
        ))
    } else if has("3") {
        Some(model([535.4, 539.2, 320.1, 247.6], None))
    } else {
        None
    }
}

#[allow(clippy::excessive_precision)]
/// The Bonn RGB-D Dynamic calibration (all sequences), 640×480, 5000/m.
pub fn bonn_camera() -> CameraModel {
    model(
        [542.822841, 542.576870, 315.593520, 237.756098],
        Some([0.039903, -0.099343, -0.000730, -0.000144, 0.0]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_follows_the_sequence_name() {
        let k = tum_camera("rgbd_dataset_freiburg1_rpy_head240").unwrap();
        assert!((f64::from(k.intrinsics.fx) - 517.306408).abs() < 1e-4);
        assert!(
            tum_camera("rgbd_dataset_freiburg3_walking_xyz")
                .unwrap()
                .distortion
                .is_none()
        );
        assert!(tum_camera("my_kitchen").is_none());
    }

    #[test]
    fn list_errors_name_file_and_line() {
        let dir = std::env::temp_dir().join(format!("pgslam-list-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("rgb.txt");
        for (text, want) in [
            (
                "# c\n1.0 rgb/1.png\n0.5 rgb/2.png\n",
                "rgb.txt:3: timestamp 0.5 does not increase",
            ),
            ("1.0\n", "rgb.txt:1: expected"),
            ("abc rgb/1.png\n", "rgb.txt:1: 'abc'"),
            ("# only a comment\n", "no entries"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = read_list(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
        }
        std::fs::write(&p, "1.0 rgb/1.png\r\n2.0 rgb/2.png\r\n").unwrap();
        assert_eq!(read_list(&p).unwrap().len(), 2);
    }
}
