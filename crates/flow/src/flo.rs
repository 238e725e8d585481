//! Middlebury `.flo` files: the tag 202021.25 (f32), width and height (i32), then u, v
//! interleaved per pixel, row-major, all little-endian. Confidence is not stored; read
//! fields have confidence 1 except where a component is unknown (|value| > 1e9, the
//! Middlebury convention), which gets 0.

use std::path::Path;

use crate::{Error, FlowField, Result};

const TAG: f32 = 202_021.25;
/// Middlebury marks unknown flow with values above this.
const UNKNOWN: f32 = 1e9;

/// Writes `flow` to `path`.
///
/// # Errors
/// An I/O error naming the file.
pub fn write_flo(path: &Path, flow: &FlowField) -> Result<()> {
    let mut bytes = Vec::with_capacity(12 + flow.uv().len() * 8);
    bytes.extend_from_slice(&TAG.to_le_bytes());
    bytes.extend_from_slice(&(flow.width() as i32).to_le_bytes());
    bytes.extend_from_slice(&(flow.height() as i32).to_le_bytes());
    for [u, v] in flow.uv() {
        bytes.extend_from_slice(&u.to_le_bytes());
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a `.flo` file.
///
/// # Errors
/// A missing file, a wrong tag, a non-positive or implausible size, or a truncated or
/// oversized payload — each naming the file.
pub fn read_flo(path: &Path) -> Result<FlowField> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |message: String| Error::Format {
        path: path.to_path_buf(),
        message,
    };
    if bytes.len() < 12 {
        return Err(bad(format!(
            "{} bytes: shorter than the header",
            bytes.len()
        )));
    }
    let word = |i: usize| [bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]];
    let tag = f32::from_le_bytes(word(0));
    if tag != TAG {
        return Err(bad(format!("tag {tag} is not 202021.25: not a .flo file")));
    }
    let (w, h) = (i32::from_le_bytes(word(4)), i32::from_le_bytes(word(8)));
    if w <= 0 || h <= 0 || w > 1 << 15 || h > 1 << 15 {
        return Err(bad(format!("implausible size {w}×{h}")));
    }
    let n = w as usize * h as usize;
    let expected = 12 + 8 * n;
    if bytes.len() != expected {
        return Err(bad(format!(
            "{} bytes for a {w}×{h} field (expected {expected})",
            bytes.len()
        )));
    }
    let uv: Vec<[f32; 2]> = (0..n)
        .map(|i| {
            let o = 12 + 8 * i;
            [f32::from_le_bytes(word(o)), f32::from_le_bytes(word(o + 4))]
        })
        .collect();
    let mut field = FlowField::from_uv(w as u32, h as u32, uv)?;
    let unknown: Vec<bool> = field
        .uv()
        .iter()
        .map(|[u, v]| !(u.abs() <= UNKNOWN && v.abs() <= UNKNOWN))
        .collect();
    for (c, unknown) in field.confidences_mut().iter_mut().zip(unknown) {
        if unknown {
            *c = 0.0;
        }
    }
    Ok(field)
}
