//! Synthetic RGB-D frames of the body model: a supine subject under a ceiling pinhole
//! camera, depth by ray casting the posed (and perturbed) skin with parry3d, Gaussian depth
//! noise, missing depth, an occluded arm, keypoints read from the rendered images the way a
//! camera front end reads them, a shaded RGB image and a segmentation mask.
//!
//! Everything here is **synthetic**: a [`SyntheticFrame`] converts to a [`BodyObservation`]
//! with source `synthetic` and `synthetic: true`, and to a `CameraFrame` with
//! `synthetic: true`. Rendering is seeded ([`SceneOptions::seed`]) and deterministic: the
//! same model, macros and options give bit-identical frames.
//!
//! The frames avoid the inverse crime: the keypoints are surface points of the rendered
//! skin (back-projected depth at the detected pixel), not the model's joints, and the rendered
//! skin carries per-vertex shape noise, weight beyond the macro box (extrapolated) and the
//! age and proportions macros, none of which the fit can produce.
//!
//! [`BodyObservation`]: same_schemas::BodyObservation

mod camera;
mod error;
mod frame;
mod keypoints;
mod noise;
pub mod png;
mod raycast;
mod render;
mod scene;
mod shade;
pub mod study;
mod subject;

use std::path::Path;

pub use camera::PinholeCamera;
pub use error::SynthError;
pub use frame::{GroundTruth, SyntheticFrame};
pub use raycast::PixelLabel;
pub use render::render;
pub use scene::{SceneOptions, Side, default_camera, supine_rotation};
pub use subject::{
    BODY_DENSITY_KG_M3, Sex, ShapedSubject, SubjectSpec, shape_subject, stature_and_bmi,
};

impl SyntheticFrame {
    /// Writes `depth.png` (16-bit millimetres), `rgb.png` and `mask.png` (labels
    /// [`PixelLabel::code`]) into `dir`, which must exist.
    pub fn write_images(&self, dir: &Path) -> Result<(), SynthError> {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        png::write_depth_mm(&dir.join("depth.png"), w, h, &self.depth_mm)?;
        png::write_rgb(&dir.join("rgb.png"), w, h, &self.rgb)?;
        let mask: Vec<u8> = self.mask.iter().map(|l| l.code()).collect();
        png::write_grey(&dir.join("mask.png"), w, h, &mask)
    }
}
