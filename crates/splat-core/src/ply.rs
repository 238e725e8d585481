//! 3DGS PLY files: the layout that the reference implementation, SuperSplat, SIBR and most splat
//! viewers read.
//!
//! One `vertex` element, `binary_little_endian`, float properties
//! `x y z nx ny nz f_dc_0..2 f_rest_* opacity scale_0..2 rot_0..3`, where `opacity` is the logit,
//! `scale_*` the log-scales, `rot_*` the quaternion in **w, x, y, z** order, and `f_rest_*` the
//! higher SH coefficients channel-major (`f_rest_{c·K + k}` = coefficient k of channel c, K per
//! channel). This module is the only place that converts those to the in-memory layout
//! (glam's x, y, z, w quaternions; `sh_rest` coefficient-major).
//!
//! [`PlyLayout::WithTags`] appends `uint local_map_id, object_id`; readers that look properties
//! up by name ignore them, and [`read_ply`] restores them when present.

use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::Path;

use glam::{Quat, Vec3};

use crate::gaussians::NO_TAG;
use crate::{Error, GaussianCloud, Result};

/// Which properties [`write_ply`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyLayout {
    /// Exactly the 3DGS layout (for viewers with a fixed struct layout).
    Standard,
    /// The 3DGS layout plus `local_map_id` and `object_id`.
    WithTags,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `cloud` as a 3DGS PLY file.
///
/// # Errors
/// [`Error::Io`] when the file cannot be written, [`Error::SizeMismatch`] for an inconsistent
/// cloud.
pub fn write_ply(path: &Path, cloud: &GaussianCloud, layout: PlyLayout) -> Result<()> {
    cloud.validate()?;
    let rest = cloud.sh_rest_per_gaussian();
    let per_channel = rest / 3;
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by pgslam splat-core\n\
         element vertex {}\n",
        cloud.len()
    );
    for name in [
        "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2",
    ] {
        header += &format!("property float {name}\n");
    }
    for i in 0..rest {
        header += &format!("property float f_rest_{i}\n");
    }
    for name in [
        "opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3",
    ] {
        header += &format!("property float {name}\n");
    }
    if layout == PlyLayout::WithTags {
        header += "property uint local_map_id\nproperty uint object_id\n";
    }
    header += "end_header\n";

    let file = std::fs::File::create(path).map_err(io_err(path))?;
    let mut w = BufWriter::new(file);
    let mut buf = Vec::with_capacity(4 * (17 + rest + 2));
    w.write_all(header.as_bytes()).map_err(io_err(path))?;
    for i in 0..cloud.len() {
        buf.clear();
        let q = cloud.rotations[i];
        let mut floats: Vec<f32> = Vec::with_capacity(17 + rest);
        floats.extend(cloud.means[i].to_array());
        floats.extend([0.0; 3]);
        floats.extend(cloud.sh_dc[i].to_array());
        let sh = &cloud.sh_rest[i * rest..(i + 1) * rest];
        for c in 0..3 {
            for k in 0..per_channel {
                floats.push(sh[k * 3 + c]);
            }
        }
        floats.push(cloud.opacity_logits[i]);
        floats.extend(cloud.log_scales[i].to_array());
        floats.extend([q.w, q.x, q.y, q.z]);
        for f in floats {
            buf.extend_from_slice(&f.to_le_bytes());
        }
        if layout == PlyLayout::WithTags {
            buf.extend_from_slice(&cloud.local_map_ids[i].to_le_bytes());
            buf.extend_from_slice(&cloud.object_ids[i].to_le_bytes());
        }
        w.write_all(&buf).map_err(io_err(path))?;
    }
    w.flush().map_err(io_err(path))
}

/// A scalar PLY property type.
#[derive(Clone, Copy, Debug)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    fn read(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => f64::from(b[0] as i8),
            Self::U8 => f64::from(b[0]),
            Self::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Self::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

struct Element {
    name: String,
    count: usize,
    props: Vec<(String, Scalar)>,
}

/// Reads a 3DGS PLY file (binary little-endian; properties looked up by name).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::InvalidPly`] naming the header line or
/// vertex and property for anything malformed: another format, a missing property, list
/// properties in the vertex element, an `f_rest` count that is no SH degree, truncated data, or
/// non-finite values.
pub fn read_ply(path: &Path) -> Result<GaussianCloud> {
    let bad = |reason: String| Error::InvalidPly {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut r = BufReader::new(file);
    let elements = read_header(&mut r, &bad)?;

    let mut cloud = None;
    for el in &elements {
        let stride: usize = el.props.iter().map(|p| p.1.size()).sum();
        if el.name != "vertex" {
            // Skip other elements' data (all-scalar, so fixed size).
            let skip = (stride * el.count) as u64;
            let got = std::io::copy(&mut (&mut r).take(skip), &mut std::io::sink())
                .map_err(io_err(path))?;
            if got != skip {
                return Err(bad(format!("element '{}' is truncated", el.name)));
            }
            continue;
        }
        cloud = Some(read_vertices(&mut r, el, stride, &bad)?);
        break;
    }
    cloud.ok_or_else(|| bad("no 'vertex' element".into()))
}

fn read_header(r: &mut impl BufRead, bad: &dyn Fn(String) -> Error) -> Result<Vec<Element>> {
    let mut elements: Vec<Element> = Vec::new();
    let mut line = String::new();
    for n in 1.. {
        line.clear();
        let got = r
            .read_line(&mut line)
            .map_err(|e| bad(format!("header line {n}: {e}")))?;
        if got == 0 {
            return Err(bad(format!("header ends at line {n} without 'end_header'")));
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["ply"] if n == 1 => {}
            _ if n == 1 => return Err(bad("not a PLY file (first line is not 'ply')".into())),
            ["format", "binary_little_endian", _] => {}
            ["format", f, ..] => {
                return Err(bad(format!(
                    "header line {n}: format '{f}' not supported (only binary_little_endian)"
                )));
            }
            ["comment", ..] | ["obj_info", ..] | [] => {}
            ["element", name, count] => {
                let count = count
                    .parse()
                    .map_err(|_| bad(format!("header line {n}: bad element count '{count}'")))?;
                elements.push(Element {
                    name: (*name).to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            ["property", "list", ..] => {
                return Err(bad(format!(
                    "header line {n}: list properties are not supported"
                )));
            }
            ["property", ty, name] => {
                let ty = Scalar::parse(ty)
                    .ok_or_else(|| bad(format!("header line {n}: unknown type '{ty}'")))?;
                let el = elements
                    .last_mut()
                    .ok_or_else(|| bad(format!("header line {n}: property before any element")))?;
                el.props.push(((*name).to_string(), ty));
            }
            ["end_header"] => return Ok(elements),
            _ => {
                return Err(bad(format!(
                    "header line {n}: cannot parse '{}'",
                    line.trim_end()
                )));
            }
        }
    }
    unreachable!("the header loop only ends by returning")
}

fn read_vertices(
    r: &mut impl Read,
    el: &Element,
    stride: usize,
    bad: &dyn Fn(String) -> Error,
) -> Result<GaussianCloud> {
    let find = |name: &str| -> Option<(usize, crate::ply::Scalar)> {
        let mut off = 0;
        for (n, ty) in &el.props {
            if n == name {
                return Some((off, *ty));
            }
            off += ty.size();
        }
        None
    };
    let need =
        |name: &str| find(name).ok_or_else(|| bad(format!("vertex property '{name}' missing")));
    let names = [
        "x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
        "rot_0", "rot_1", "rot_2", "rot_3",
    ];
    let cols: Vec<(usize, Scalar)> = names.iter().map(|n| need(n)).collect::<Result<_>>()?;
    let n_rest = el
        .props
        .iter()
        .filter(|p| p.0.starts_with("f_rest_"))
        .count();
    let degree = match n_rest {
        0 => 0,
        9 => 1,
        24 => 2,
        45 => 3,
        k => {
            return Err(bad(format!(
                "{k} f_rest properties match no SH degree (0, 9, 24, 45)"
            )));
        }
    };
    let rest_cols: Vec<(usize, Scalar)> = (0..n_rest)
        .map(|i| need(&format!("f_rest_{i}")))
        .collect::<Result<_>>()?;
    let tag_cols = (find("local_map_id"), find("object_id"));

    let mut cloud = GaussianCloud::with_sh_degree(degree)?;
    let per_channel = n_rest / 3;
    let mut row = vec![0u8; stride];
    for i in 0..el.count {
        r.read_exact(&mut row)
            .map_err(|_| bad(format!("data ends at vertex {i} of {}", el.count)))?;
        let get = |(off, ty): (usize, Scalar)| ty.read(&row[off..]) as f32;
        let v: Vec<f32> = cols.iter().map(|&c| get(c)).collect();
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(format!(
                "vertex {i}: property '{}' is not finite",
                names[k]
            )));
        }
        cloud.means.push(Vec3::new(v[0], v[1], v[2]));
        cloud.sh_dc.push(Vec3::new(v[3], v[4], v[5]));
        cloud.opacity_logits.push(v[6]);
        cloud.log_scales.push(Vec3::new(v[7], v[8], v[9]));
        cloud
            .rotations
            .push(Quat::from_xyzw(v[11], v[12], v[13], v[10]));
        let start = cloud.sh_rest.len();
        cloud.sh_rest.resize(start + n_rest, 0.0);
        for c in 0..3 {
            for k in 0..per_channel {
                cloud.sh_rest[start + k * 3 + c] = get(rest_cols[c * per_channel + k]);
            }
        }
        let tag = |col: Option<(usize, Scalar)>| {
            col.map_or(NO_TAG, |(off, ty)| ty.read(&row[off..]) as u32)
        };
        cloud.local_map_ids.push(tag(tag_cols.0));
        cloud.object_ids.push(tag(tag_cols.1));
    }
    Ok(cloud)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(degree: u8) -> GaussianCloud {
        let mut c = GaussianCloud::with_sh_degree(degree).unwrap();
        for i in 0..5 {
            let f = i as f32;
            c.push(crate::GaussianInit {
                mean: Vec3::new(f, -f, 0.5 * f),
                scale: Vec3::new(0.1, 0.2, 0.3) * (1.0 + f),
                rotation: Quat::from_xyzw(0.1 * f, 0.2, -0.3, 0.9).normalize(),
                opacity: 0.1 + 0.15 * f,
                color: Vec3::new(0.1, 0.5, 0.9),
            });
            c.local_map_ids[i] = i as u32;
            c.object_ids[i] = 100 + i as u32;
        }
        for (k, v) in c.sh_rest.iter_mut().enumerate() {
            *v = k as f32 * 0.01;
        }
        c
    }

    #[test]
    fn round_trip_preserves_every_value_and_tags() {
        let dir = std::env::temp_dir().join(format!("splat-ply-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for degree in [0, 3] {
            let c = cloud(degree);
            let p = dir.join(format!("tags{degree}.ply"));
            write_ply(&p, &c, PlyLayout::WithTags).unwrap();
            assert_eq!(read_ply(&p).unwrap(), c);
            let p = dir.join(format!("std{degree}.ply"));
            write_ply(&p, &c, PlyLayout::Standard).unwrap();
            let back = read_ply(&p).unwrap();
            assert_eq!(back.means, c.means);
            assert_eq!(back.sh_rest, c.sh_rest);
            assert!(back.object_ids.iter().all(|&t| t == NO_TAG));
        }
    }

    #[test]
    fn standard_layout_has_the_3dgs_header() {
        let dir = std::env::temp_dir().join(format!("splat-ply-h-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("h.ply");
        write_ply(&p, &cloud(1), PlyLayout::Standard).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        let props: Vec<&str> = text
            .lines()
            .take_while(|l| *l != "end_header")
            .filter_map(|l| l.strip_prefix("property float "))
            .collect();
        assert_eq!(
            &props[..9],
            &[
                "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"
            ]
        );
        assert_eq!(props[9], "f_rest_0");
        assert_eq!(
            &props[18..],
            &[
                "opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"
            ]
        );
    }

    #[test]
    fn malformed_files_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("splat-ply-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.ply");
        write_ply(&good, &cloud(0), PlyLayout::Standard).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            ("trunc.ply", bytes[..bytes.len() - 7].to_vec(), "data ends at vertex 4"),
            ("ascii.ply", b"ply\nformat ascii 1.0\nend_header\n".to_vec(), "format 'ascii'"),
            ("nohdr.ply", b"PNG...".to_vec(), "not a PLY"),
            (
                "missing.ply",
                b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nend_header\n".to_vec(),
                "'y' missing",
            ),
        ];
        for (name, data, want) in cases {
            let p = dir.join(name);
            std::fs::write(&p, data).unwrap();
            let e = read_ply(&p).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains(name), "{name}: {e}");
        }
        let e = read_ply(&dir.join("absent.ply")).unwrap_err().to_string();
        assert!(e.contains("absent.ply"), "{e}");
    }
}
