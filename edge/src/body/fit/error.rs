//! Errors of the body fit.

use same_schemas::KeypointName;

use crate::body::BodyError;
use crate::mesh_io::MeshError;

/// Everything that can go wrong while fitting the body model to an observation.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// A keypoint position or confidence is NaN or infinite.
    #[error("keypoint `{}`: {field} is not finite", name.as_str())]
    NonFiniteKeypoint {
        name: KeypointName,
        field: &'static str,
    },
    /// A keypoint confidence is outside `[0, 1]`.
    #[error("keypoint `{}`: confidence {confidence} is outside [0, 1]", name.as_str())]
    BadConfidence { name: KeypointName, confidence: f64 },
    /// Fewer usable keypoints (mapped to the model, confidence above the threshold) than the
    /// fit needs.
    #[error("{usable} usable keypoints, the fit needs at least {needed}")]
    TooFewKeypoints { usable: usize, needed: usize },
    /// The usable keypoints do not fix a rotation (collinear, coincident or all of one weight
    /// zero).
    #[error("degenerate keypoints: {0}")]
    DegenerateKeypoints(String),
    /// The observed skin is not a usable whole-body surface.
    #[error("skin: {0}")]
    Skin(#[from] MeshError),
    /// The skin has too few vertices for the requested sampling.
    #[error("skin: {vertices} vertices, the fit needs at least {needed}")]
    SkinTooSmall { vertices: usize, needed: usize },
    /// The observation breaks the schema's rules or cannot be converted.
    #[error("observation: {0}")]
    Observation(String),
    /// A field of view is empty, not finite, or cannot start a fit.
    #[error("field of view: {0}")]
    FieldOfView(String),
    /// The options are inconsistent.
    #[error("fit options: {0}")]
    Options(String),
    /// The body model failed (bad macros, rig).
    #[error(transparent)]
    Body(#[from] BodyError),
    /// The optimisation produced a non-finite cost.
    #[error("the optimisation diverged (non-finite cost)")]
    Diverged,
}
