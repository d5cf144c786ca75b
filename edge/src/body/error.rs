//! Errors of the body model.

use std::path::PathBuf;

/// Everything that can go wrong while reading MakeHuman sources, building or loading the
/// body-model asset, or evaluating the model.
#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A MakeHuman source file is malformed.
    #[error("{path}:{line}: {reason}")]
    Source {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    /// A JSON source file does not have the expected structure.
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// The rig or the weights are inconsistent with the mesh.
    #[error("rig: {0}")]
    Rig(String),
    /// The asset bytes are not a valid body-model asset.
    #[error("asset: {0}")]
    Asset(String),
    /// A macro parameter is outside the range the model supports.
    #[error("macro parameter `{field}` = {value}: {reason}")]
    Macro {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A pose does not match the rig.
    #[error("pose: {0}")]
    Pose(String),
    /// A joint transform is not a similarity (rotation, translation, positive scale).
    #[error("joint transform: {0}")]
    Transform(String),
    /// The ACS cannot be built from the rig.
    #[error("ACS: {0}")]
    Acs(String),
}

impl BodyError {
    /// Wraps an I/O error with the path it concerns.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        BodyError::Io {
            path: path.into(),
            source,
        }
    }
}
