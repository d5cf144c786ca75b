//! Wavefront OBJ through `tobj`.

use std::path::Path;

use super::{Format, Limits, MeshError, RawMesh};

/// Every object and group, polygons triangulated; materials are not loaded. `tobj` holds no
/// more than the text describes; each model's counts are checked against `limits` before
/// they are copied.
pub(super) fn read(path: &Path, bytes: &[u8], limits: &Limits) -> Result<RawMesh, MeshError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..tobj::LoadOptions::default()
    };
    let (models, _materials) = tobj::load_obj_buf(&mut &bytes[..], &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| MeshError::parse(path, Format::Obj, e.to_string()))?;
    let mut raw = RawMesh::default();
    for model in &models {
        raw.check_growth(
            (model.mesh.positions.len() / 3) as u64,
            (model.mesh.indices.len() / 3) as u64,
            limits,
        )
        .map_err(|e| MeshError::too_large(path, Format::Obj, e))?;
        let base = raw.positions.len() as u64;
        raw.positions.extend(
            model
                .mesh
                .positions
                .chunks_exact(3)
                .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]),
        );
        raw.triangles.extend(
            model
                .mesh
                .indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]].map(|i| base + u64::from(i))),
        );
    }
    Ok(raw)
}
