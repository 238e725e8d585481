//! NumPy `.npy` arrays and `.npz` archives (a zip of `.npy` members), enough for SMPL model
//! files: little-endian floats and integers of any width, C or Fortran order; written as
//! little-endian f64 / i64, C order, stored uncompressed.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::Path;

use crate::{Error, Result};

/// A dense array of any numeric type, converted to f64, in C (row-major) order.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Values in C order.
    pub data: Vec<f64>,
}

impl Array {
    /// An array from its shape and C-order data.
    ///
    /// # Errors
    /// When the data length is not the product of the shape.
    pub fn new(shape: Vec<usize>, data: Vec<f64>) -> Result<Self> {
        let n: usize = shape.iter().product();
        if n != data.len() {
            return Err(Error::Invalid(format!(
                "{} values for shape {shape:?}",
                data.len()
            )));
        }
        Ok(Self { shape, data })
    }
}

/// Parses the `.npy` bytes of one array; `name` labels errors.
fn parse(bytes: &[u8], name: &str) -> std::result::Result<Array, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(format!("{name}: not an .npy array"));
    }
    let (major, rest) = (bytes[6], &bytes[8..]);
    let (header_len, offset) = match major {
        1 => (u16::from_le_bytes([rest[0], rest[1]]) as usize, 10),
        2 | 3 if rest.len() >= 4 => (
            u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize,
            12,
        ),
        v => return Err(format!("{name}: .npy version {v} is not supported")),
    };
    let header = bytes
        .get(offset..offset + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| format!("{name}: truncated or non-text .npy header"))?;
    let field = |key: &str| -> std::result::Result<&str, String> {
        let start = header
            .find(&format!("'{key}'"))
            .ok_or_else(|| format!("{name}: header lacks '{key}'"))?;
        Ok(header[start + key.len() + 2..].trim_start_matches([':', ' ']))
    };
    let descr = field("descr")?;
    let descr = descr
        .strip_prefix('\'')
        .and_then(|d| d.split('\'').next())
        .ok_or_else(|| format!("{name}: unreadable descr"))?;
    let fortran = field("fortran_order")?.starts_with("True");
    let shape_text = field("shape")?;
    let inner = shape_text
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| format!("{name}: unreadable shape"))?;
    let shape: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| format!("{name}: bad dimension {s:?}"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let n: usize = shape.iter().product();
    let payload = &bytes[offset + header_len..];
    let (little, kind, width) = {
        let mut c = descr.chars();
        let order = c.next().unwrap_or('?');
        let kind = c.next().unwrap_or('?');
        let width: usize = c.as_str().parse().unwrap_or(0);
        (order == '<' || order == '|', kind, width)
    };
    if !little && width > 1 {
        return Err(format!("{name}: big-endian {descr} is not supported"));
    }
    if payload.len() < n * width {
        return Err(format!(
            "{name}: {} payload bytes for {n} × {descr}",
            payload.len()
        ));
    }
    let value = |i: usize| -> std::result::Result<f64, String> {
        let b = &payload[i * width..(i + 1) * width];
        let mut w8 = [0u8; 8];
        w8[..width.min(8)].copy_from_slice(&b[..width.min(8)]);
        Ok(match (kind, width) {
            ('f', 4) => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            ('f', 8) => f64::from_le_bytes(w8),
            ('i', 1) => f64::from(b[0] as i8),
            ('i', 2) => f64::from(i16::from_le_bytes([b[0], b[1]])),
            ('i', 4) => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            ('i', 8) => i64::from_le_bytes(w8) as f64,
            ('u', 1) | ('b', 1) => f64::from(b[0]),
            ('u', 2) => f64::from(u16::from_le_bytes([b[0], b[1]])),
            ('u', 4) => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            ('u', 8) => u64::from_le_bytes(w8) as f64,
            _ => return Err(format!("{name}: dtype {descr} is not supported")),
        })
    };
    let flat: Vec<f64> = (0..n).map(value).collect::<std::result::Result<_, _>>()?;
    let data = if fortran && shape.len() > 1 {
        // Fortran order: the first index varies fastest.
        let mut c = vec![0.0; n];
        let mut idx = vec![0usize; shape.len()];
        for v in flat {
            let mut off = 0;
            for (d, i) in shape.iter().zip(&idx) {
                off = off * d + i;
            }
            c[off] = v;
            for (i, d) in idx.iter_mut().zip(&shape) {
                *i += 1;
                if *i < *d {
                    break;
                }
                *i = 0;
            }
        }
        c
    } else {
        flat
    };
    Ok(Array { shape, data })
}

/// The `.npy` bytes of an array, as little-endian f64 or (when `integer`) i64.
fn serialize(a: &Array, integer: bool) -> Vec<u8> {
    let dims: Vec<String> = a.shape.iter().map(ToString::to_string).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let descr = if integer { "<i8" } else { "<f8" };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Pad so the payload starts on a 64-byte boundary, as numpy does.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in &a.data {
        if integer {
            out.extend_from_slice(&(*v as i64).to_le_bytes());
        } else {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Reads every array of an `.npz` file, keyed by member name without `.npy`.
///
/// # Errors
/// A missing file, a broken zip, or a member that is not a supported `.npy` array — each
/// naming the file and the member.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, Array>> {
    let fmt = |message: String| Error::Format {
        path: path.to_path_buf(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| fmt(format!("not an .npz (zip): {e}")))?;
    let mut out = BTreeMap::new();
    for i in 0..zip.len() {
        let mut member = zip.by_index(i).map_err(|e| fmt(e.to_string()))?;
        let name = member
            .name()
            .map_err(|e| fmt(e.to_string()))?
            .trim_end_matches(".npy")
            .to_string();
        let mut bytes = Vec::new();
        member
            .read_to_end(&mut bytes)
            .map_err(|e| fmt(format!("{name}: {e}")))?;
        out.insert(name.clone(), parse(&bytes, &name).map_err(fmt)?);
    }
    Ok(out)
}

/// Writes arrays to an `.npz` file; the names in `integer` are stored as i64, the rest f64.
///
/// # Errors
/// An I/O error naming the file.
pub fn write_npz(path: &Path, arrays: &BTreeMap<String, Array>, integer: &[&str]) -> Result<()> {
    let io = |e: std::io::Error| Error::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut zip = zip::ZipWriter::new(file);
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, a) in arrays {
        zip.start_file(format!("{name}.npy"), opts)
            .map_err(|e| io(std::io::Error::other(e)))?;
        zip.write_all(&serialize(a, integer.contains(&name.as_str())))
            .map_err(io)?;
    }
    zip.finish().map_err(|e| io(std::io::Error::other(e)))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrays_round_trip_and_fortran_order_is_transposed() {
        let a = Array::new(vec![2, 3], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        assert_eq!(parse(&serialize(&a, false), "a").unwrap(), a);
        assert_eq!(parse(&serialize(&a, true), "a").unwrap(), a);
        // numpy.asfortranarray([[1,2,3],[4,5,6]], dtype='<i4').tobytes('A') with its header.
        let mut header = "{'descr': '<i4', 'fortran_order': True, 'shape': (2, 3), }".to_string();
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
        bytes.extend_from_slice(header.as_bytes());
        for v in [1i32, 4, 2, 5, 3, 6] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(parse(&bytes, "f").unwrap(), a);
    }

    #[test]
    fn broken_arrays_are_errors() {
        assert!(parse(b"hello", "x").unwrap_err().contains("not an .npy"));
        let a = Array::new(vec![4], vec![1.0; 4]).unwrap();
        let bytes = serialize(&a, false);
        assert!(
            parse(&bytes[..bytes.len() - 3], "y")
                .unwrap_err()
                .contains("payload")
        );
    }
}
