//! STL (ascii and binary) through `stl_io`.

use std::io::Cursor;
use std::path::Path;

use super::{Format, Limits, MeshError, RawMesh};

/// Bytes of a binary STL's header (80) and triangle count (4).
const BINARY_HEADER: u64 = 84;
/// Bytes of one binary STL triangle: normal, three corners (12 `f32`) and the attribute.
const BINARY_TRIANGLE: u64 = 50;

/// The facets; `stl_io` already merges their identical corners. A binary file's declared
/// triangle count is checked against `limits` and the file's length before it is read.
pub(super) fn read(path: &Path, bytes: &[u8], limits: &Limits) -> Result<RawMesh, MeshError> {
    let parse = |e: std::io::Error| MeshError::parse(path, Format::Stl, e.to_string());
    let mut cursor = Cursor::new(bytes);
    let mut triangles = stl_io::create_stl_reader(&mut cursor).map_err(parse)?;
    // A binary reader knows its declared count; an ascii one counts no more than its text.
    if let (declared, Some(upper)) = triangles.size_hint()
        && declared == upper
    {
        let declared = declared as u64;
        Limits::check("triangles", declared, limits.max_triangles)
            .map_err(|e| MeshError::too_large(path, Format::Stl, e))?;
        let need = BINARY_HEADER + declared * BINARY_TRIANGLE;
        if need > bytes.len() as u64 {
            return Err(MeshError::parse(
                path,
                Format::Stl,
                format!(
                    "{declared} triangles declared need {need} bytes; the file has {}",
                    bytes.len()
                ),
            ));
        }
    }
    let mesh = triangles.as_indexed_triangles().map_err(parse)?;
    Ok(RawMesh {
        positions: mesh.vertices.iter().map(|v| v.0.map(f64::from)).collect(),
        triangles: mesh
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u64))
            .collect(),
    })
}
