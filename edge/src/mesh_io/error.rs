//! Errors of the mesh reader.

use std::path::PathBuf;

use super::{Format, LimitExceeded, Units};

/// Everything that can go wrong while reading a mesh file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The extension is not one of `glb`, `obj`, `ply`, `stl` (any case).
    #[error("{path}: unknown mesh extension `{extension}` (expected glb, obj, ply or stl)")]
    UnknownExtension { path: PathBuf, extension: String },
    /// The file is not valid in its format.
    #[error("{path}: invalid {format} file: {reason}")]
    Parse {
        path: PathBuf,
        format: Format,
        reason: String,
    },
    /// The file holds (or declares) more than a cap of [`super::Limits`].
    #[error("{path}: {format} file too large: {source}")]
    TooLarge {
        path: PathBuf,
        format: Format,
        #[source]
        source: LimitExceeded,
    },
    /// The file holds no triangle (after dropping degenerate ones).
    #[error("{path}: the mesh has no triangles")]
    Empty { path: PathBuf },
    /// A triangle indexes past the vertices.
    #[error("{path}: triangle {triangle} indexes vertex {index} of {vertices}")]
    BadIndex {
        path: PathBuf,
        triangle: usize,
        index: u64,
        vertices: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("{path}: vertex {vertex} is not finite")]
    NonFinite { path: PathBuf, vertex: usize },
    /// A body skin whose largest bounding-box side is outside [`super::SKIN_EXTENT_M`].
    #[error(
        "{path}: largest bounding-box side is {extent_m:.3} m read as {units}: wrongly scaled: {hint}"
    )]
    WronglyScaled {
        path: PathBuf,
        extent_m: f64,
        units: Units,
        hint: &'static str,
    },
}

impl MeshError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        MeshError::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn too_large(
        path: impl Into<PathBuf>,
        format: Format,
        source: LimitExceeded,
    ) -> Self {
        MeshError::TooLarge {
            path: path.into(),
            format,
            source,
        }
    }

    pub(crate) fn parse(
        path: impl Into<PathBuf>,
        format: Format,
        reason: impl Into<String>,
    ) -> Self {
        MeshError::Parse {
            path: path.into(),
            format,
            reason: reason.into(),
        }
    }
}
