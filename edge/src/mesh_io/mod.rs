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
//!
//! Every reader stays within [`Limits`]: a cap on vertices and triangles (checked before a
//! list grows past it, and a declared count before anything is read), on PLY elements, and on
//! the GLB node visits (nodes may share children, so a small file can describe 2^48 paths).

mod error;
pub mod glb;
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

/// What one mesh file may hold. The caps are 4x the wire's ([`same_schemas::limits`]):
/// a file's mesh is welded and may be decimated before it is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Most vertices read (before welding).
    pub max_vertices: u64,
    /// Most triangles read (after fan triangulation).
    pub max_triangles: u64,
    /// Most node visits of a GLB scene walk (each path from a root to a node is one visit).
    pub max_node_visits: u64,
    /// Most elements declared in a PLY header.
    pub max_elements: usize,
}

impl Limits {
    /// The caps [`read`] applies.
    pub const DEFAULT: Limits = Limits {
        max_vertices: 4 * same_schemas::limits::MAX_MESH_VERTICES as u64,
        max_triangles: 4 * same_schemas::limits::MAX_MESH_TRIANGLES as u64,
        max_node_visits: 65_536,
        max_elements: 64,
    };

    /// A `what` count (`vertices`, `triangles`, `node visits`, `elements`) against its cap.
    pub(crate) fn check(what: &'static str, count: u64, max: u64) -> Result<(), LimitExceeded> {
        if count > max {
            Err(LimitExceeded { what, count, max })
        } else {
            Ok(())
        }
    }
}

impl Default for Limits {
    fn default() -> Self {
        Limits::DEFAULT
    }
}

/// A count past its cap in [`Limits`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{count} {what}, more than the {max} allowed")]
pub struct LimitExceeded {
    /// What was counted: `vertices`, `triangles`, `node visits` or `elements`.
    pub what: &'static str,
    /// The count reached or declared.
    pub count: u64,
    /// The cap.
    pub max: u64,
}

/// Triangles as a format reader returns them: positions in the file's units (and frame),
/// triangles indexing them, not yet checked.
#[derive(Debug, Default)]
pub(crate) struct RawMesh {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u64; 3]>,
}

impl RawMesh {
    /// Appends a polygon as a fan of triangles around its first corner, within `limits`.
    pub(crate) fn push_polygon(
        &mut self,
        corners: &[u64],
        limits: &Limits,
    ) -> Result<(), LimitExceeded> {
        let added = corners.len().saturating_sub(2) as u64;
        self.check_growth(0, added, limits)?;
        if let Some((&first, rest)) = corners.split_first() {
            for pair in rest.windows(2) {
                self.triangles.push([first, pair[0], pair[1]]);
            }
        }
        Ok(())
    }

    /// Checks that `vertices` more vertices and `triangles` more triangles stay within
    /// `limits` (before they are pushed).
    pub(crate) fn check_growth(
        &self,
        vertices: u64,
        triangles: u64,
        limits: &Limits,
    ) -> Result<(), LimitExceeded> {
        Limits::check(
            "vertices",
            (self.positions.len() as u64).saturating_add(vertices),
            limits.max_vertices,
        )?;
        Limits::check(
            "triangles",
            (self.triangles.len() as u64).saturating_add(triangles),
            limits.max_triangles,
        )
    }
}

/// Reads the mesh at `path`, whose coordinates are in `units`, as a [`TriMesh`] in metres
/// (see the module documentation for what each format contributes).
pub fn read(path: &Path, units: Units) -> Result<TriMesh, MeshError> {
    let format = Format::from_path(path)?;
    let bytes = std::fs::read(path).map_err(|e| MeshError::io(path, e))?;
    decode(path, format, &bytes, units, &Limits::DEFAULT)
}

/// Decodes the bytes of a `format` mesh file, whose coordinates are in `units`, within
/// `limits`, as a [`TriMesh`] in metres; `path` only names the file in errors.
pub fn decode(
    path: &Path,
    format: Format,
    bytes: &[u8],
    units: Units,
    limits: &Limits,
) -> Result<TriMesh, MeshError> {
    let raw = match format {
        Format::Glb => glb::read(path, bytes, limits)?,
        Format::Obj => obj::read(path, bytes, limits)?,
        Format::Ply => ply::read(path, bytes, limits)?,
        Format::Stl => stl::read(path, bytes, limits)?,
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
