//! Wavefront OBJ export of a mesh, and import through `tobj`.

use std::io::Write;
use std::path::Path;

use glam::DVec3;

use crate::{Error, Result};

/// Writes vertices and triangles as an OBJ file (1-based indices).
///
/// # Errors
/// An I/O error naming the file.
pub fn write_obj(path: &Path, vertices: &[DVec3], faces: &[[u32; 3]]) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    for v in vertices {
        writeln!(out, "v {:.6} {:.6} {:.6}", v.x, v.y, v.z).map_err(io)?;
    }
    for f in faces {
        writeln!(out, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).map_err(io)?;
    }
    out.flush().map_err(io)
}

/// Reads the first mesh of an OBJ file (triangulated), as vertices and triangles.
///
/// # Errors
/// A missing or malformed file, or one without a mesh, naming the file.
pub fn read_obj(path: &Path) -> Result<(Vec<DVec3>, Vec<[u32; 3]>)> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..tobj::LoadOptions::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| Error::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mesh = &models
        .first()
        .ok_or_else(|| Error::Format {
            path: path.to_path_buf(),
            message: "no mesh in the file".into(),
        })?
        .mesh;
    let vertices = mesh
        .positions
        .chunks(3)
        .map(|p| DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        .collect();
    let faces = mesh.indices.chunks(3).map(|f| [f[0], f[1], f[2]]).collect();
    Ok((vertices, faces))
}
