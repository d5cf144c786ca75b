//! Typed errors of ARI: cohort import, prior training, the prior asset and instantiation.

use std::path::PathBuf;

use thiserror::Error;

use super::skeleton::Joint;

/// Everything that can go wrong in ARI. Every variant names what it was working on.
#[derive(Debug, Error)]
pub enum AriError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: NIfTI: {message}")]
    Nifti { path: PathBuf, message: String },
    /// A NIfTI header claiming more voxels than the reader takes (checked before any voxel
    /// is decompressed).
    #[error("{path}: NIfTI volume of {dims:?} voxels, more than the {max_voxels} allowed")]
    NiftiTooLarge {
        path: PathBuf,
        dims: [usize; 3],
        max_voxels: u64,
    },
    /// A NIfTI voxel-to-world affine with a NaN or infinite entry.
    #[error("{path}: NIfTI voxel-to-world affine is not finite")]
    NiftiAffine { path: PathBuf },
    #[error("{path}: label table: {message}")]
    LabelTable { path: PathBuf, message: String },
    #[error("{path}: cohort: {message}")]
    Cohort { path: PathBuf, message: String },
    #[error("{path}: mesh: {source}")]
    Mesh {
        path: PathBuf,
        #[source]
        source: crate::mesh_io::MeshError,
    },
    /// A skin mesh without triangles.
    #[error("subject `{subject}`: the skin is empty")]
    EmptySkin { subject: String },
    /// A skin whose size is not that of a body in metres (a millimetre file read as metres).
    #[error(
        "subject `{subject}`: skin extent {extent_m} m lies outside {min_m}..={max_m} m; wrong units?"
    )]
    SkinScale {
        subject: String,
        extent_m: f64,
        min_m: f64,
        max_m: f64,
    },
    /// The body model could not be fitted to a subject's skin (its conditioning skeleton).
    #[error("subject `{subject}`: body fit: {message}")]
    BodyFit { subject: String, message: String },
    /// A rig or skeleton that lacks a joint the prior needs.
    #[error("the skeleton has no `{}` joint", .0.as_str())]
    MissingJoint(Joint),
    /// Hips and shoulders that do not span an anatomical frame, or a trunk of implausible size.
    #[error("degenerate rig: {0}")]
    DegenerateRig(String),
    /// An organ the prior has no entry for.
    #[error("organ `{0}` is not in the prior")]
    UnknownOrgan(String),
    /// Too few usable samples to fit an organ's prior.
    #[error("organ `{organ}`: {message}")]
    Training { organ: String, message: String },
    /// A prior asset that does not parse, has the wrong version or inconsistent sizes.
    #[error("prior asset: {0}")]
    Asset(String),
}

impl AriError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
