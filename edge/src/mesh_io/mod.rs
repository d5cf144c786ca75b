//! The one mesh reader: GLB, OBJ, PLY and STL files to a welded, outward-oriented triangle
//! mesh in metres.
//!
//! [`read`] picks the format from the extension, converts the file's [`Units`] to metres,
//! welds vertices with identical positions, drops triangles that become degenerate, removes
//! unreferenced vertices, orients closed meshes outward by their signed volume and computes
//! area-weighted outward vertex normals. [`read_skin`] adds the sanity check of a whole-body
//! skin's size. The result, a [`TriMesh`], converts to the wire [`same_schemas::Mesh`] in
//! `world` (the frame of the file).
//!
//! | format | what is read |
//! |---|---|
//! | GLB | every triangle primitive (lists, strips, fans) of the default scene (or of every scene when there is none), with the node transforms applied; mirroring transforms keep the winding outward; other primitive modes are skipped |
//! | OBJ | every object and group, polygons fan-triangulated; points, lines and materials ignored |
//! | PLY | ascii, binary little- and big-endian; `vertex` `x y z` and `face` `vertex_indices` (or `vertex_index`) lists, polygons fan-triangulated; other elements and properties skipped |
//! | STL | ascii and binary |

mod error;
mod glb;
mod obj;
mod ply;
mod stl;
mod trimesh;

use std::fmt;
use std::path::Path;
use std::str::FromStr;

pub use error::MeshError;
pub use trimesh::{TriMesh, vertex_normals};

/// Accepted range of the largest bounding-box side of a whole-body skin, metres.
pub const SKIN_EXTENT_M: std::ops::RangeInclusive<f64> = 0.3..=5.0;

/// Length unit of the coordinates stored in a mesh file (`--units m|mm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Units {
    /// Metres.
    #[default]
    M,
    /// Millimetres.
    Mm,
}

impl Units {
    /// Metres per file unit.
    pub fn metres_per_unit(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Mm => 1e-3,
        }
    }

    /// The CLI spelling, `m` or `mm`.
    pub fn as_str(self) -> &'static str {
        match self {
            Units::M => "m",
            Units::Mm => "mm",
        }
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A `--units` value that is neither `m` nor `mm`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown units `{0}` (expected m or mm)")]
pub struct UnknownUnits(pub String);

impl FromStr for Units {
    type Err = UnknownUnits;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "m" => Ok(Units::M),
            "mm" => Ok(Units::Mm),
            other => Err(UnknownUnits(other.to_owned())),
        }
    }
}

/// A mesh file format, chosen by the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Glb,
    Obj,
    Ply,
    Stl,
}

impl Format {
    /// The format of `path`'s extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, MeshError> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match extension.as_str() {
            "glb" => Ok(Format::Glb),
            "obj" => Ok(Format::Obj),
            "ply" => Ok(Format::Ply),
            "stl" => Ok(Format::Stl),
            _ => Err(MeshError::UnknownExtension {
                path: path.to_owned(),
                extension,
            }),
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::Glb => "GLB",
            Format::Obj => "OBJ",
            Format::Ply => "PLY",
            Format::Stl => "STL",
        })
    }
}

/// Triangles as a format reader returns them: positions in the file's units (and frame),
/// triangles indexing them, not yet checked.
#[derive(Debug, Default)]
pub(crate) struct RawMesh {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u64; 3]>,
}

impl RawMesh {
    /// Appends a polygon as a fan of triangles around its first corner.
    pub(crate) fn push_polygon(&mut self, corners: &[u64]) {
        if let Some((&first, rest)) = corners.split_first() {
            for pair in rest.windows(2) {
                self.triangles.push([first, pair[0], pair[1]]);
            }
        }
    }
}

/// Reads the mesh at `path`, whose coordinates are in `units`, as a [`TriMesh`] in metres
/// (see the module documentation for what each format contributes).
pub fn read(path: &Path, units: Units) -> Result<TriMesh, MeshError> {
    let format = Format::from_path(path)?;
    let bytes = std::fs::read(path).map_err(|e| MeshError::io(path, e))?;
    let raw = match format {
        Format::Glb => glb::read(path, &bytes)?,
        Format::Obj => obj::read(path, &bytes)?,
        Format::Ply => ply::read(path, &bytes)?,
        Format::Stl => stl::read(path, &bytes)?,
    };
    TriMesh::from_raw(path, raw, units)
}

/// Reads a whole-body skin: [`read`], then checks that the largest side of its bounding box
/// lies in [`SKIN_EXTENT_M`], which catches a millimetre file read as metres and the reverse.
pub fn read_skin(path: &Path, units: Units) -> Result<TriMesh, MeshError> {
    let mesh = read(path, units)?;
    mesh.check_skin_scale(path, units)?;
    Ok(mesh)
}

#[cfg(test)]
mod tests;
