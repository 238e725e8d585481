//! Timestamped pose sequences and the TUM trajectory format
//! (`timestamp tx ty tz qx qy qz qw`, one pose per line, `#` comments).

use std::path::Path;

use glam::{DQuat, DVec3};
use splat_core::Pose;

use crate::error::{data_lines, read_text};
use crate::{Error, Result};

/// Poses `world_from_camera` (or `world_from_body`) at increasing or arbitrary timestamps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Seconds, one per pose.
    pub timestamps: Vec<f64>,
    /// One per timestamp.
    pub poses: Vec<Pose>,
}

impl Trajectory {
    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether the trajectory holds no pose.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Appends a pose.
    pub fn push(&mut self, timestamp_s: f64, pose: Pose) {
        self.timestamps.push(timestamp_s);
        self.poses.push(pose);
    }

    /// Parses TUM-format text; `path` names the source in errors.
    ///
    /// # Errors
    /// [`Error::Parse`] with the line number for a line without 8 numbers, a non-finite value,
    /// or a zero quaternion.
    pub fn parse_tum(text: &str, path: &Path) -> Result<Self> {
        let mut t = Self::default();
        for (n, line) in data_lines(text) {
            let bad = |reason: String| Error::Parse {
                path: path.to_path_buf(),
                line: n,
                reason,
            };
            let v: Vec<f64> = line
                .split(|c: char| c.is_whitespace() || c == ',')
                .filter(|s| !s.is_empty())
                .map(|s| {
                    s.parse::<f64>()
                        .map_err(|_| bad(format!("'{s}' is not a number")))
                })
                .collect::<Result<_>>()?;
            if v.len() != 8 {
                return Err(bad(format!(
                    "expected 8 values (timestamp tx ty tz qx qy qz qw), found {}",
                    v.len()
                )));
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("value {} is not finite", k + 1)));
            }
            let pose = Pose::try_new(
                DQuat::from_xyzw(v[4], v[5], v[6], v[7]),
                DVec3::new(v[1], v[2], v[3]),
            )
            .map_err(|e| bad(e.to_string()))?;
            t.push(v[0], pose);
        }
        Ok(t)
    }

    /// Reads a TUM trajectory file.
    ///
    /// # Errors
    /// [`Error::Io`] if unreadable, [`Error::Parse`] as in [`Trajectory::parse_tum`].
    pub fn read_tum(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        Self::parse_tum(&text, path)
    }

    /// The trajectory as TUM text (timestamps with 6 decimals, values with 9).
    pub fn to_tum(&self) -> String {
        let mut s = String::from(TUM_HEADER);
        for (t, p) in self.timestamps.iter().zip(&self.poses) {
            s += &tum_line(*t, p);
        }
        s
    }

    /// Writes a TUM trajectory file.
    ///
    /// # Errors
    /// [`Error::Io`] if the file cannot be written.
    pub fn write_tum(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_tum()).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The comment line that starts a TUM trajectory file.
pub const TUM_HEADER: &str = "# timestamp tx ty tz qx qy qz qw\n";

/// One pose as a TUM trajectory line, newline included (timestamp with 6 decimals, values
/// with 9): what [`Trajectory::to_tum`] writes per pose, for writers that stream a trajectory.
pub fn tum_line(t: f64, p: &Pose) -> String {
    let (q, x) = (p.rotation, p.translation);
    format!(
        "{t:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}\n",
        x.x, x.y, x.z, q.x, q.y, q.z, q.w
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_comments_blank_lines_and_crlf_and_round_trips() {
        let text = "# header\r\n\r\n1.0 1 2 3 0 0 0 1\r\n  2.5 0 0 0 0 0 0.7071068 0.7071068\n";
        let t = Trajectory::parse_tum(text, Path::new("t.txt")).unwrap();
        assert_eq!(t.timestamps, vec![1.0, 2.5]);
        let back = Trajectory::parse_tum(&t.to_tum(), Path::new("u.txt")).unwrap();
        assert_eq!(back.timestamps, t.timestamps);
        assert!((back.poses[1].rotation.dot(t.poses[1].rotation) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn malformed_lines_name_file_and_line() {
        for (text, want) in [
            ("1 2 3\n", "expected 8 values"),
            ("# c\n1 0 0 0 0 0 0 x\n", "'x' is not a number"),
            ("1 nan 0 0 0 0 0 1\n", "not finite"),
            ("1 0 0 0 0 0 0 0\n", "zero length"),
        ] {
            let e = Trajectory::parse_tum(text, Path::new("gt.txt"))
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("gt.txt:") && e.contains(want), "{e}");
        }
        let e = Trajectory::parse_tum("# c\n1 2\n", Path::new("gt.txt"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("gt.txt:2:"), "{e}");
    }
}
