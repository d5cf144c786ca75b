//! Shared set-up of the camera tests: the fetched BlazePose models and the committed data.

use std::path::PathBuf;

use same_edge::camera::{BlazePose, RgbImage};

/// `edge/tests/data/camera`.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/camera")
}

/// The fetched BlazePose directory: `$SAME_MODELS_DIR/blazepose`, else
/// `~/.cache/same/models/blazepose`. `None` (the caller skips, saying so) when it is absent;
/// in CI (`CI` set) the models are fetched by `.ci/run`, so their absence fails the test.
pub fn model_dir() -> Option<PathBuf> {
    use same_schemas::local::{FETCH_MODELS, models_dir, require};
    let dir = models_dir().join("blazepose");
    require(dir.join("pose_landmark_full.tflite"), FETCH_MODELS)?;
    require(dir.join("pose_detection.tflite"), FETCH_MODELS)?;
    Some(dir)
}

/// The loaded models, or `None` (skip) as [`model_dir`].
#[allow(dead_code)]
pub fn blazepose() -> Option<BlazePose> {
    model_dir().map(|d| BlazePose::load(&d).expect("BlazePose loads"))
}

/// A committed test image.
#[allow(dead_code)]
pub fn image(name: &str) -> RgbImage {
    same_edge::camera::image::read_png(&data_dir().join(name), &Default::default())
        .expect("test image")
}
