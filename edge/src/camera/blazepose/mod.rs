//! MediaPipe BlazePose (Apache-2.0; the `pose_detection` and `pose_landmark_full` models of
//! `mediapipe==0.10.21`) on the candle interpreter, with MediaPipe's pre- and
//! post-processing for a single image (its "static image mode"):
//!
//! 1. the image, letterboxed to 224 x 224 (values in `[-1, 1]`, black borders), goes through
//!    the detector; anchors decode, weighted NMS keeps the best person ([`detector`]);
//! 2. its keypoints give the rotated, 1.25-scaled square ROI ([`roi`]);
//! 3. the ROI, cropped to 256 x 256 (values in `[0, 1]`, edge pixels repeated), goes through
//!    the landmark model: 33 landmarks (heatmap-refined, projected to the image), world
//!    landmarks and the segmentation mask ([`landmarks`]).

pub mod detector;
pub mod landmarks;
pub mod roi;

use std::path::Path;

use detector::Detection;
use landmarks::{Landmark, Mask};
use roi::Roi;

use super::CameraError;
use super::image::{Border, PixelRect, RgbImage, crop};
use super::tflite::{self, ConvPath, Interpreter, Output};

/// The detector's file in the BlazePose model directory.
pub const DETECTOR_FILE: &str = "pose_detection.tflite";
/// The full landmark model's file in the BlazePose model directory.
pub const LANDMARK_FILE: &str = "pose_landmark_full.tflite";
/// Minimum pose-presence score of the landmark model (`min_tracking_confidence`).
pub const MIN_POSE_SCORE: f32 = 0.5;

/// The raw outputs of the landmark model on one crop.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkOutputs {
    /// 39 x 5: x, y, z (crop pixels), visibility and presence logits.
    pub landmarks: Vec<f32>,
    /// Pose presence, `[0, 1]`.
    pub pose_score: f32,
    /// 39 x 3 world landmarks, metres.
    pub world: Vec<f32>,
    /// 256 x 256 segmentation logits.
    pub segmentation: Vec<f32>,
    /// 64 x 64 x 39 heatmap logits.
    pub heatmap: Vec<f32>,
}

/// A person found in an image.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// The detection, normalized image coordinates.
    pub detection: Detection,
    /// The landmark crop, normalized image coordinates.
    pub roi: Roi,
    /// The 33 body landmarks in BlazePose order, normalized image coordinates.
    pub landmarks: Vec<Landmark>,
    /// The 33 world landmarks, metres, origin between the hips (BlazePose's frame, not
    /// `camera`).
    pub world: Vec<[f32; 3]>,
    /// Pose presence, `[0, 1]`.
    pub pose_score: f32,
    /// Person probability per image pixel.
    pub mask: Mask,
}

/// The two BlazePose models, loaded.
#[derive(Debug)]
pub struct BlazePose {
    detector: Interpreter,
    landmarker: Interpreter,
    anchors: Vec<[f32; 2]>,
}

fn output<'a>(outs: &'a [Output], shape: &[usize], model: &str) -> Result<&'a [f32], CameraError> {
    outs.iter()
        .find(|o| o.shape == shape)
        .map(|o| o.data.as_slice())
        .ok_or_else(|| CameraError::ModelOutput(format!("{model}: no output of shape {shape:?}")))
}

impl BlazePose {
    /// Loads [`DETECTOR_FILE`] and [`LANDMARK_FILE`] from `dir` (the `blazepose` folder of
    /// the models directory) and checks their inputs and outputs.
    pub fn load(dir: &Path) -> Result<Self, CameraError> {
        let load = |file: &str| {
            let path = dir.join(file);
            tflite::load(&path).map_err(|source| CameraError::Model {
                path: path.display().to_string(),
                source,
            })
        };
        let detector = load(DETECTOR_FILE)?;
        let landmarker = load(LANDMARK_FILE)?;
        let d = detector::INPUT_SIZE;
        let l = landmarks::INPUT_SIZE;
        if detector.input_shape() != [1, d, d, 3] || landmarker.input_shape() != [1, l, l, 3] {
            return Err(CameraError::ModelOutput(format!(
                "model inputs {:?} and {:?}, expected 224 and 256 square RGB",
                detector.input_shape(),
                landmarker.input_shape()
            )));
        }
        let anchors = detector::anchors();
        let blaze = BlazePose {
            detector,
            landmarker,
            anchors,
        };
        blaze.check_outputs()?;
        Ok(blaze)
    }

    fn check_outputs(&self) -> Result<(), CameraError> {
        let has = |m: &Interpreter, shape: &[usize]| {
            m.graph()
                .outputs
                .iter()
                .any(|&o| m.graph().tensors[o].shape == shape)
        };
        let n = landmarks::MODEL_LANDMARKS;
        let ok = has(
            &self.detector,
            &[1, detector::NUM_ANCHORS, detector::NUM_COORDS],
        ) && has(&self.detector, &[1, detector::NUM_ANCHORS, 1])
            && has(&self.landmarker, &[1, n * 5])
            && has(&self.landmarker, &[1, n * 3])
            && has(&self.landmarker, &[1, 1])
            && has(&self.landmarker, &[1, 256, 256, 1])
            && has(&self.landmarker, &[1, 64, 64, n]);
        if ok {
            Ok(())
        } else {
            Err(CameraError::ModelOutput(
                "the models' outputs are not BlazePose's".into(),
            ))
        }
    }

    /// The same models with their convolutions on `path` (the default is the faster
    /// [`ConvPath::Direct`]; [`ConvPath::Candle`] is the benches' baseline).
    pub fn with_conv_path(self, path: ConvPath) -> Self {
        BlazePose {
            detector: self.detector.with_conv_path(path),
            landmarker: self.landmarker.with_conv_path(path),
            anchors: self.anchors,
        }
    }

    /// The detector's interpreter.
    pub fn detector(&self) -> &Interpreter {
        &self.detector
    }

    /// The landmark model's interpreter.
    pub fn landmarker(&self) -> &Interpreter {
        &self.landmarker
    }

    /// Raw detector outputs `(regressors 2254 x 12, logits 2254)` of a 224 x 224 input.
    pub fn run_detector(&self, input: &[f32]) -> Result<(Vec<f32>, Vec<f32>), CameraError> {
        let outs = self.detector.run(input)?;
        let r = output(
            &outs,
            &[1, detector::NUM_ANCHORS, detector::NUM_COORDS],
            "detector",
        )?;
        let s = output(&outs, &[1, detector::NUM_ANCHORS, 1], "detector")?;
        Ok((r.to_vec(), s.to_vec()))
    }

    /// Raw landmark-model outputs of a 256 x 256 input.
    pub fn run_landmarker(&self, input: &[f32]) -> Result<LandmarkOutputs, CameraError> {
        let outs = self.landmarker.run(input)?;
        let n = landmarks::MODEL_LANDMARKS;
        let m = "landmark model";
        Ok(LandmarkOutputs {
            landmarks: output(&outs, &[1, n * 5], m)?.to_vec(),
            pose_score: output(&outs, &[1, 1], m)?.first().copied().unwrap_or(0.0),
            world: output(&outs, &[1, n * 3], m)?.to_vec(),
            segmentation: output(&outs, &[1, 256, 256, 1], m)?.to_vec(),
            heatmap: output(&outs, &[1, 64, 64, n], m)?.to_vec(),
        })
    }

    /// The best person detection in `image`, normalized image coordinates, or `None`.
    pub fn detect(&self, image: &RgbImage) -> Result<Option<Detection>, CameraError> {
        let (w, h) = (image.width() as f64, image.height() as f64);
        let side = w.max(h);
        let rect = PixelRect {
            centre: [w / 2.0, h / 2.0],
            size: [side, side],
            rotation: 0.0,
        };
        let n = detector::INPUT_SIZE;
        let input = crop(image, &rect, n, Border::Zero, 2.0 / 255.0, -1.0);
        let (regressors, logits) = self.run_detector(&input)?;
        let candidates = detector::decode(&regressors, &logits, &self.anchors);
        let padding = [
            ((1.0 - w / side) / 2.0) as f32,
            ((1.0 - h / side) / 2.0) as f32,
        ];
        Ok(detector::best(&candidates).map(|d| detector::remove_letterbox(&d, padding)))
    }

    /// Landmarks, world landmarks and mask of the person in `roi` of `image`.
    pub fn landmarks_in(
        &self,
        image: &RgbImage,
        detection: Detection,
        roi: Roi,
    ) -> Result<Pose, CameraError> {
        let rect = roi.pixels(image.width(), image.height());
        let n = landmarks::INPUT_SIZE;
        let input = crop(image, &rect, n, Border::Replicate, 1.0 / 255.0, 0.0);
        let raw = self.run_landmarker(&input)?;
        let local = landmarks::decode(&raw.landmarks, &raw.heatmap, [64, 64]);
        let mut all = landmarks::project(&local, &roi);
        all.truncate(landmarks::BODY_LANDMARKS);
        let mut world = landmarks::world(&raw.world, &roi);
        world.truncate(landmarks::BODY_LANDMARKS);
        let mask = landmarks::mask(&raw.segmentation, &rect, image.width(), image.height());
        Ok(Pose {
            detection,
            roi,
            landmarks: all,
            world,
            pose_score: raw.pose_score,
            mask,
        })
    }

    /// The person in `image`: detection, ROI, landmarks, mask; `None` when the detector
    /// finds no one or the landmark model's presence score is below [`MIN_POSE_SCORE`].
    pub fn estimate(&self, image: &RgbImage) -> Result<Option<Pose>, CameraError> {
        let Some(detection) = self.detect(image)? else {
            return Ok(None);
        };
        let roi = roi::roi_from_detection(&detection, image.width(), image.height());
        let pose = self.landmarks_in(image, detection, roi)?;
        Ok((pose.pose_score >= MIN_POSE_SCORE).then_some(pose))
    }
}
