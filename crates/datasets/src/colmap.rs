//! COLMAP text models (`cameras.txt`, `images.txt`) and dense depth maps (`*.geometric.bin`),
//! as NeuMan ships them.

use std::path::Path;

use glam::{DQuat, DVec3};
use splat_core::{DepthImage, Image, Intrinsics, Pose};

use crate::CameraModel;
use crate::{Error, Result};

/// The first camera of `cameras.txt` (NeuMan sequences have one). Depth scale 1: COLMAP depth
/// maps are already in reconstruction units.
pub(crate) fn read_camera(path: &Path) -> Result<CameraModel> {
    let text = crate::error::read_text(path)?;
    // NeuMan sequences have one camera: the first data line.
    if let Some((n, line)) = crate::error::data_lines(&text).next() {
        let bad = |reason: String| Error::Parse {
            path: path.to_path_buf(),
            line: n,
            reason,
        };
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() < 5 {
            return Err(bad(format!(
                "expected 'ID MODEL WIDTH HEIGHT PARAMS…', found '{line}'"
            )));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| bad(format!("'{s}' is not a number")))
        };
        let (width, height) = (num(w[2])? as u32, num(w[3])? as u32);
        let p: Vec<f64> = w[4..].iter().map(|s| num(s)).collect::<Result<_>>()?;
        let need = |n: usize| {
            if p.len() == n {
                Ok(())
            } else {
                Err(bad(format!(
                    "{} takes {n} parameters, found {}",
                    w[1],
                    p.len()
                )))
            }
        };
        let (k, distortion) = match w[1] {
            "SIMPLE_PINHOLE" => {
                need(3)?;
                ([p[0], p[0], p[1], p[2]], None)
            }
            "PINHOLE" => {
                need(4)?;
                ([p[0], p[1], p[2], p[3]], None)
            }
            "SIMPLE_RADIAL" => {
                need(4)?;
                ([p[0], p[0], p[1], p[2]], Some([p[3], 0.0, 0.0, 0.0, 0.0]))
            }
            "RADIAL" => {
                need(5)?;
                ([p[0], p[0], p[1], p[2]], Some([p[3], p[4], 0.0, 0.0, 0.0]))
            }
            "OPENCV" => {
                need(8)?;
                (
                    [p[0], p[1], p[2], p[3]],
                    Some([p[4], p[5], p[6], p[7], 0.0]),
                )
            }
            other => return Err(bad(format!("camera model {other} is not supported"))),
        };
        let intrinsics = Intrinsics::try_new(
            k[0] as f32,
            k[1] as f32,
            k[2] as f32,
            k[3] as f32,
            width,
            height,
        )
        .map_err(|e| bad(e.to_string()))?;
        return Ok(CameraModel {
            intrinsics,
            distortion,
            depth_scale: 1.0,
            depth_distortion: None,
            vignetting: None,
        });
    }
    Err(Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        reason: "no camera".into(),
    })
}

/// `(image name, world_from_camera)` for every image of `images.txt`, sorted by name.
pub(crate) fn read_images(path: &Path) -> Result<Vec<(String, Pose)>> {
    let text = crate::error::read_text(path)?;
    // Each image takes two lines (pose, then its 2D points, which may be empty).
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim_start().starts_with('#'))
        .collect();
    let mut out = Vec::new();
    for pair in lines.chunks(2) {
        let (i, line) = pair[0];
        if line.trim().is_empty() {
            continue;
        }
        let bad = |reason: String| Error::Parse {
            path: path.to_path_buf(),
            line: i + 1,
            reason,
        };
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() != 10 {
            return Err(bad(format!(
                "expected 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME', found {} fields",
                w.len()
            )));
        }
        let v: Vec<f64> = w[1..8]
            .iter()
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| bad(format!("'{s}' is not a number")))
            })
            .collect::<Result<_>>()?;
        let camera_from_world = Pose::try_new(
            DQuat::from_xyzw(v[1], v[2], v[3], v[0]),
            DVec3::new(v[4], v[5], v[6]),
        )
        .map_err(|e| bad(e.to_string()))?;
        out.push((w[9].to_string(), camera_from_world.inverse()));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

/// A COLMAP dense depth map: text header `W&H&C&`, then W·H·C little-endian f32, column-major
/// over (width, height, channel), i.e. row-major pixels for one channel.
pub(crate) fn read_depth_bin(path: &Path, size: (u32, u32)) -> Result<DepthImage> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |reason: String| Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        reason,
    };
    let mut fields = Vec::new();
    let mut pos = 0;
    while fields.len() < 3 {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'&')
            .ok_or_else(|| bad("header 'W&H&C&' not found".into()))?;
        let s = std::str::from_utf8(&bytes[pos..pos + end])
            .map_err(|_| bad("header is not text".into()))?;
        fields.push(
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(format!("bad header field '{s}'")))?,
        );
        pos += end + 1;
    }
    let (w, h, c) = (fields[0], fields[1], fields[2]);
    if c != 1 || (w as u32, h as u32) != size {
        return Err(bad(format!(
            "depth map is {w}×{h}×{c}, expected {}×{}×1",
            size.0, size.1
        )));
    }
    let data = &bytes[pos..];
    if data.len() != 4 * w * h {
        return Err(bad(format!(
            "expected {} bytes of depth, found {}",
            4 * w * h,
            data.len()
        )));
    }
    let depth = data
        .chunks_exact(4)
        .map(|b| {
            let d = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            if d.is_finite() && d > 0.0 { d } else { 0.0 }
        })
        .collect();
    Ok(Image::from_vec(w as u32, h as u32, depth).expect("size checked"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_cameras_images_and_depth_maps() {
        let dir = std::env::temp_dir().join(format!("pgslam-colmap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cams = dir.join("cameras.txt");
        std::fs::write(
            &cams,
            "# c\n1 OPENCV 4 3 100 101 2 1.5 0.1 0.01 0.001 0.002\n",
        )
        .unwrap();
        let cam = read_camera(&cams).unwrap();
        assert_eq!((cam.intrinsics.fx, cam.intrinsics.width), (100.0, 4));
        assert_eq!(cam.distortion.unwrap()[2], 0.001);
        std::fs::write(&cams, "1 FISHEYE 4 3 1 2 3\n").unwrap();
        assert!(
            read_camera(&cams)
                .unwrap_err()
                .to_string()
                .contains("cameras.txt:1")
        );

        let imgs = dir.join("images.txt");
        std::fs::write(
            &imgs,
            "# header\n2 1 0 0 0 0 0 1 1 00001.png\n\n1 1 0 0 0 1 2 3 1 00000.png\n10 20 -1\n",
        )
        .unwrap();
        let list = read_images(&imgs).unwrap();
        assert_eq!(list[0].0, "00000.png");
        // camera_from_world translation (1,2,3) with identity rotation: camera at (−1,−2,−3).
        assert_eq!(list[0].1.translation, DVec3::new(-1.0, -2.0, -3.0));

        let bin = dir.join("d.geometric.bin");
        let mut bytes = b"2&1&1&".to_vec();
        for v in [1.5f32, -1.0] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(&bin, &bytes).unwrap();
        assert_eq!(
            read_depth_bin(&bin, (2, 1)).unwrap().as_slice(),
            &[1.5, 0.0]
        );
        assert!(read_depth_bin(&bin, (3, 1)).is_err());
    }
}
