//! STL (ascii and binary) through `stl_io`.

use std::io::Cursor;
use std::path::Path;

use super::{Format, MeshError, RawMesh};

/// The facets; `stl_io` already merges their identical corners.
pub(super) fn read(path: &Path, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let mesh = stl_io::read_stl(&mut Cursor::new(bytes))
        .map_err(|e| MeshError::parse(path, Format::Stl, e.to_string()))?;
    Ok(RawMesh {
        positions: mesh.vertices.iter().map(|v| v.0.map(f64::from)).collect(),
        triangles: mesh
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u64))
            .collect(),
    })
}
