//! Camera models of the datasets: pinhole intrinsics, OpenCV radial-tangential distortion,
//! depth scale, the radial sensor corrections (`crate::radial`), the camera file users write for
//! their own recordings, and undistortion.

use std::path::Path;

use serde::Deserialize;
use splat_core::{DepthImage, Image, Intrinsics, RgbImage};

use crate::radial::{DepthCorrection, Vignetting, normalised_pixels};

use crate::{Error, Result};

/// Intrinsics of the raw images, their distortion, the depth PNG scale and the radial sensor
/// corrections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Pinhole intrinsics (also those of the undistorted images).
    pub intrinsics: Intrinsics,
    /// OpenCV `k1, k2, p1, p2, k3`; `None` = images are already undistorted.
    pub distortion: Option<[f64; 5]>,
    /// Depth PNG units per metre (TUM/Bonn: 5000; RealSense: usually 1000).
    pub depth_scale: f32,
    /// The depth sensor's radial depth correction `[d1, d2]` ([`DepthCorrection`]); `None` =
    /// depth as stored. No dataset's published calibration has one, so only a camera file sets
    /// it.
    pub depth_distortion: Option<[f64; 2]>,
    /// The colour lens's vignetting `[v1, v2]` ([`Vignetting`]); `None` = colour as stored.
    /// Only a camera file sets it.
    pub vignetting: Option<[f64; 2]>,
}

/// The TOML camera file (`camera.toml`) for TUM-layout folders:
/// ```toml
/// fx = 617.0
/// fy = 617.0
/// cx = 319.5
/// cy = 239.5
/// width = 640
/// height = 480
/// depth_scale = 1000.0            # depth PNG units per metre
/// distortion = [0.0, 0.0, 0.0, 0.0, 0.0]   # optional: k1 k2 p1 p2 k3
/// depth_distortion = [0.0, 0.0]            # optional: d1 d2 (DepthCorrection)
/// vignetting = [0.0, 0.0]                  # optional: v1 v2 (Vignetting)
/// ```
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: u32,
    height: u32,
    depth_scale: f32,
    distortion: Option<[f64; 5]>,
    depth_distortion: Option<[f64; 2]>,
    vignetting: Option<[f64; 2]>,
}

/// Image sides a camera file may give: 4 px still halves (`resolution = "half"`), and above
/// 16384 px a frame would not fit in memory anyway.
const SIDE_PX: std::ops::RangeInclusive<u32> = 4..=16384;

/// Values a valid TOML file can hold but no camera has: the first as `(key, reason)`.
fn check_ranges(f: &CameraFile) -> std::result::Result<(), (&'static str, String)> {
    for (key, side) in [("width", f.width), ("height", f.height)] {
        if !SIDE_PX.contains(&side) {
            return Err((key, format!("{key} = {side} px: must be in [4, 16384]")));
        }
    }
    let (w, h) = (f.width as f32, f.height as f32);
    for (key, c, side) in [("cx", f.cx, w), ("cy", f.cy, h)] {
        if !(0.0..=side).contains(&c) {
            return Err((
                key,
                format!("{key} = {c}: the principal point must lie in the image, [0, {side}]"),
            ));
        }
    }
    // 0.1 × the side is a field of view of 170°, 100 × the side one of 0.6°.
    for (key, focal, side) in [("fx", f.fx, w), ("fy", f.fy, h)] {
        if !(0.1 * side..=100.0 * side).contains(&focal) {
            return Err((
                key,
                format!(
                    "{key} = {focal} px: must be in [{}, {}] (0.1 to 100 times the image side)",
                    0.1 * side,
                    100.0 * side
                ),
            ));
        }
    }
    Ok(())
}

impl CameraModel {
    /// Reads a camera file (format in the docs of this module's `CameraFile`; see the README).
    ///
    /// # Errors
    /// [`Error::Io`] if unreadable, [`Error::Parse`] for bad TOML, unknown keys or invalid values.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        let bad = |line: usize, reason: String| Error::Parse {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let f: CameraFile = toml::from_str(&text).map_err(|e| {
            let line = e
                .span()
                .map_or(0, |s| text[..s.start].lines().count().max(1));
            bad(line, e.message().to_string())
        })?;
        let intrinsics = Intrinsics::try_new(f.fx, f.fy, f.cx, f.cy, f.width, f.height)
            .map_err(|e| bad(0, e.to_string()))?;
        // A key's own line, for the editor to jump to.
        let line_of = |key: &str| {
            text.lines()
                .position(|l| l.trim_start().starts_with(key))
                .map_or(0, |i| i + 1)
        };
        check_ranges(&f).map_err(|(key, reason)| bad(line_of(key), reason))?;
        if !(f.depth_scale > 0.0 && f.depth_scale.is_finite()) {
            return Err(bad(0, format!("depth_scale {} must be > 0", f.depth_scale)));
        }
        if let Some(d) = f.distortion
            && d.iter().any(|v| !v.is_finite())
        {
            return Err(bad(0, "distortion coefficients must be finite".into()));
        }
        if let Some(d) = f.depth_distortion {
            DepthCorrection::try_new(intrinsics, d)
                .map_err(|reason| bad(line_of("depth_distortion"), reason))?;
        }
        if let Some(v) = f.vignetting {
            Vignetting::try_new(intrinsics, v)
                .map_err(|reason| bad(line_of("vignetting"), reason))?;
        }
        Ok(Self {
            intrinsics,
            distortion: f.distortion,
            depth_scale: f.depth_scale,
            depth_distortion: f.depth_distortion,
            vignetting: f.vignetting,
        })
    }

    /// The depth correction this camera's raw depth images need; `None` without one.
    ///
    /// # Panics
    /// If `depth_distortion` was set by hand to coefficients [`DepthCorrection::try_new`]
    /// refuses (a camera file's are checked when it is read).
    pub fn depth_correction(&self) -> Option<DepthCorrection> {
        self.depth_distortion.map(|d| {
            DepthCorrection::try_new(self.intrinsics, d).expect("checked depth_distortion")
        })
    }

    /// The vignetting this camera's raw colour images need removed; `None` without one.
    ///
    /// # Panics
    /// If `vignetting` was set by hand to coefficients [`Vignetting::try_new`] refuses (a
    /// camera file's are checked when it is read).
    pub fn vignetting_correction(&self) -> Option<Vignetting> {
        self.vignetting
            .map(|v| Vignetting::try_new(self.intrinsics, v).expect("checked vignetting"))
    }

    /// Where the raw (distorted) image is sampled for each undistorted pixel, row-major.
    pub(crate) fn undistort_map(&self) -> Option<Vec<[f32; 2]>> {
        let [k1, k2, p1, p2, k3] = self.distortion?;
        let k = self.intrinsics;
        let (fx, fy, cx, cy) = (
            f64::from(k.fx),
            f64::from(k.fy),
            f64::from(k.cx),
            f64::from(k.cy),
        );
        let map = normalised_pixels(k)
            .map(|(_, _, x, y)| {
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                [(xd * fx + cx) as f32, (yd * fy + cy) as f32]
            })
            .collect();
        Some(map)
    }
}

/// Bilinear resampling of colour through an undistortion map; outside the source = black.
pub(crate) fn remap_rgb(src: &RgbImage, map: &[[f32; 2]]) -> RgbImage {
    let (w, h) = src.size();
    let data = map
        .iter()
        .map(|&[x, y]| {
            let (x0, y0) = (x.floor(), y.floor());
            if !(x0 >= 0.0 && y0 >= 0.0 && x0 + 1.0 < w as f32 && y0 + 1.0 < h as f32) {
                return [0.0; 3];
            }
            let (fx, fy) = (x - x0, y - y0);
            let (xi, yi) = (x0 as u32, y0 as u32);
            let p = |dx: u32, dy: u32| *src.get(xi + dx, yi + dy);
            let (a, b, c, d) = (p(0, 0), p(1, 0), p(0, 1), p(1, 1));
            std::array::from_fn(|ch| {
                (a[ch] * (1.0 - fx) + b[ch] * fx) * (1.0 - fy)
                    + (c[ch] * (1.0 - fx) + d[ch] * fx) * fy
            })
        })
        .collect();
    Image::from_vec(w, h, data).expect("map has one entry per pixel")
}

/// Nearest-neighbour resampling of depth (never blends across depth edges); outside = 0.
pub(crate) fn remap_depth(src: &DepthImage, map: &[[f32; 2]]) -> DepthImage {
    let (w, h) = src.size();
    let data = map
        .iter()
        .map(|&[x, y]| {
            let (xr, yr) = (x.round(), y.round());
            if xr >= 0.0 && yr >= 0.0 && xr < w as f32 && yr < h as f32 {
                *src.get(xr as u32, yr as u32)
            } else {
                0.0
            }
        })
        .collect();
    Image::from_vec(w, h, data).expect("map has one entry per pixel")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_file_errors_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("pgslam-cam-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = "fx = 500.0\nfy = 500.0\ncx = 319.5\ncy = 239.5\nwidth = 640\nheight = 480\ndepth_scale = 1000.0\n";
        let p = dir.join("camera.toml");
        std::fs::write(&p, good).unwrap();
        let cam = CameraModel::read(&p).unwrap();
        assert_eq!(cam.depth_scale, 1000.0);
        assert_eq!(cam.depth_correction(), None);
        for (text, want) in [
            (good.replace("fx = 500.0", "fx = -1.0"), "focal"),
            (good.replace("depth_scale = 1000.0\n", ""), "depth_scale"),
            (format!("{good}fps = 30\n"), "unknown field"),
            (
                good.replace("cx = 319.5", "cx = 3195.0"),
                ":3: cx = 3195: the principal point",
            ),
            (
                good.replace("width = 640", "width = 2"),
                ":5: width = 2 px: must be in",
            ),
            (
                good.replace("fy = 500.0", "fy = 1.0"),
                ":2: fy = 1 px: must be in [48, 48000]",
            ),
            (
                format!("{good}depth_distortion = [nan, 0.0]\n"),
                ":8: depth_distortion = [NaN, 0]: coefficients must be finite",
            ),
            (
                format!("{good}depth_distortion = [3.0, 0.0]\n"),
                ":8: depth_distortion = [3, 0] gives the factor 2.",
            ),
            (
                format!("{good}vignetting = [-2.0, 0.0]\n"),
                ":8: vignetting = [-2, 0] gives the factor -0.276 at pixel (0, 0): it must stay in [0.1, 2]",
            ),
            (
                format!("{good}depth_distortion = [0.1]\n"),
                ":8: invalid length 1, expected an array of length 2",
            ),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = CameraModel::read(&p).unwrap_err().to_string();
            assert!(e.contains("camera.toml") && e.contains(want), "{e}");
        }
    }

    #[test]
    fn generated_camera_files_never_panic() {
        let dir = std::env::temp_dir().join(format!("pgslam-camgen-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("camera.toml");
        let values = [
            "0",
            "-1",
            "1",
            "1e30",
            "nan",
            "inf",
            "-inf",
            "0.5",
            "4294967296",
            "\"x\"",
        ];
        let keys = ["fx", "fy", "cx", "cy", "width", "height", "depth_scale"];
        let (mut ok, mut refused) = (0, 0);
        for key in keys {
            for v in values {
                let text = keys
                    .iter()
                    .map(|k| {
                        let d = match *k {
                            "width" => "640",
                            "height" => "480",
                            "depth_scale" => "1000.0",
                            "cx" | "cy" => "200.0",
                            _ => "500.0",
                        };
                        format!("{k} = {}\n", if *k == key { v } else { d })
                    })
                    .collect::<String>();
                std::fs::write(&p, text).unwrap();
                match CameraModel::read(&p) {
                    Ok(_) => ok += 1,
                    Err(e) => {
                        assert!(e.to_string().contains("camera.toml"), "{e}");
                        refused += 1;
                    }
                }
            }
        }
        assert_eq!(ok + refused, keys.len() * values.len());
        assert!(refused > 50 && ok > 3, "{ok} read, {refused} refused");
    }

    #[test]
    fn zero_distortion_maps_pixels_to_themselves() {
        let cam = CameraModel {
            intrinsics: Intrinsics::try_new(300.0, 300.0, 10.0, 8.0, 20, 16).unwrap(),
            distortion: Some([0.0; 5]),
            depth_scale: 5000.0,
            depth_distortion: None,
            vignetting: None,
        };
        let map = cam.undistort_map().unwrap();
        assert_eq!(map[20 + 4], [4.0, 1.0]);
        let mut img = RgbImage::new(20, 16, [0.0; 3]);
        *img.get_mut(5, 5) = [1.0, 0.5, 0.25];
        let out = remap_rgb(&img, &map);
        assert_eq!(out.get(5, 5), &[1.0, 0.5, 0.25]);
    }
}
