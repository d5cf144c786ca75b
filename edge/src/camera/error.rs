//! Errors of the camera front end.

use super::png::PngError;
use super::tflite::TfliteError;

/// Everything that can go wrong between a camera frame and a body observation.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A model file is missing, corrupt or not runnable.
    #[error("model {path}: {source}")]
    Model {
        path: String,
        #[source]
        source: TfliteError,
    },
    /// A model's inputs or outputs are not those of BlazePose.
    #[error("model outputs: {0}")]
    ModelOutput(String),
    /// A model failed while running.
    #[error(transparent)]
    Run(#[from] TfliteError),
    /// The colour image is unusable.
    #[error("colour image: {0}")]
    Image(String),
    /// The depth image is unusable (empty, all missing).
    #[error("depth image: {0}")]
    Depth(String),
    /// A PNG image (`colour` or `depth`) was refused: too large for its limits, or invalid.
    #[error("{image} image: {source}")]
    Png {
        image: &'static str,
        #[source]
        source: PngError,
    },
    /// The colour image, the depth image and the intrinsics disagree in size.
    #[error("size mismatch: {0}")]
    SizeMismatch(String),
    /// The intrinsics are invalid or do not fit the image.
    #[error("intrinsics: {0}")]
    Intrinsics(String),
    /// An image storage or encoding this front end does not read.
    #[error("unsupported input: {0}")]
    Unsupported(String),
    /// No person in the colour image.
    #[error("no person found in the colour image{0}")]
    NoPerson(String),
    /// Too little of the person has depth to build a skin surface.
    #[error("skin surface: {0}")]
    Skin(String),
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    File { path: String, reason: String },
}
