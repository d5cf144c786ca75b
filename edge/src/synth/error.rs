//! Errors of the synthetic renderer.

use std::path::PathBuf;

use crate::body::BodyError;

/// Everything that can go wrong while rendering or writing a synthetic frame.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The camera is not usable (intrinsics, field of view).
    #[error("camera: {0}")]
    Camera(String),
    /// The subject cannot be built (stature, BMI out of range).
    #[error("subject: {0}")]
    Subject(String),
    /// The scene options are inconsistent.
    #[error("scene options: {0}")]
    Options(String),
    /// The body is not in front of the camera or not in the image.
    #[error("scene: {0}")]
    Scene(String),
    /// The body model failed.
    #[error(transparent)]
    Body(#[from] BodyError),
    /// The fit of a study case failed.
    #[error(transparent)]
    Fit(#[from] crate::body::fit::FitError),
    /// A file could not be written or read.
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
}

impl SynthError {
    pub(crate) fn file(path: impl Into<PathBuf>, reason: impl ToString) -> Self {
        SynthError::File {
            path: path.into(),
            reason: reason.to_string(),
        }
    }
}
