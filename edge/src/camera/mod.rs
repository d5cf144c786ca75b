//! The edge camera front end: a registered RGB-D [`CameraFrame`] to a [`BodyObservation`]
//! in `camera`: 33 BlazePose landmarks in 2D and 3D, and the patient's skin as a mesh with
//! outward normals. No Zenoh here; the edge agent calls [`Observer`]:
//!
//! ```no_run
//! use std::path::Path;
//!
//! use same_edge::camera::{CameraError, MODEL_DIR_NAME, Observer};
//! use same_schemas::{BodyObservation, CameraFrame, Envelope};
//!
//! /// The observations of received `frames`, each in the envelope that `envelope` gives it.
//! fn observe_all(
//!     models_dir: &Path,
//!     frames: &[CameraFrame],
//!     envelope: impl Fn(&CameraFrame) -> Envelope,
//! ) -> Result<Vec<BodyObservation>, CameraError> {
//!     // Once: `<models>/blazepose` (`$SAME_MODELS_DIR`, else `~/.cache/same/models`).
//!     let observer = Observer::load(&models_dir.join(MODEL_DIR_NAME))?;
//!     // Per received frame: a `BodyObservation` in `camera`.
//!     frames.iter().map(|f| observer.observe(f, envelope(f))).collect()
//! }
//! ```
//!
//! The stages: [`tflite`] reads the `.tflite` models and runs them on candle; [`blazepose`]
//! is MediaPipe's pose pipeline (detector, ROI, landmarks, mask); [`rgbd`] lifts the
//! landmarks with depth and builds the skin surface; [`frame`] decodes the frame's images ([`png`] within its [`png::Limits`]).
//! See `docs/camera.md` for what was verified against what.
//!
//! [`CameraFrame`]: same_schemas::CameraFrame
//! [`BodyObservation`]: same_schemas::BodyObservation

pub mod blazepose;
mod error;
pub mod frame;
pub mod image;
mod observer;
pub mod png;
pub mod rgbd;
pub mod tflite;

pub use blazepose::{BlazePose, Pose};
pub use error::CameraError;
pub use image::RgbImage;
pub use observer::{MODEL_DIR_NAME, MODEL_VERSION, ObserveOptions, Observer};
pub use rgbd::DepthImage;
