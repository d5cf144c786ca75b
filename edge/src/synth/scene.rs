//! What a synthetic frame shows: a subject lying supine on a bed under a ceiling camera,
//! an optional occluder over one arm, and the perturbations to apply.
//!
//! # Geometry (frame `camera`, metres)
//! The subject lies on its back with its head towards the top of the image: the model's
//! `body` axes map to `camera` as superior → −y, anterior → −z, subject's left → +x (so the
//! subject's left is on the image's right, as seen from above). The rest skin's bounding-box
//! centre is on the optical axis and its posterior-most point at [`SceneOptions::bed_distance_m`];
//! the bed is a slab whose top is that plane. A random turn about the camera axis and small
//! random joint rotations (limbs, spine, neck, clavicles, feet) are drawn from the seed.
//!
//! The occluder ([`SceneOptions::occlude_arm`]) is a 1 cm slab held 12 cm above the chosen
//! arm, covering the projection of the arm from mid upper arm to the fingertips with a 4 cm
//! margin: in the image it replaces that arm by a flat surface that is not body.

use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{PinholeCamera, SynthError};

/// A side of the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// The MakeHuman bone suffix, `L` or `R`.
    pub fn suffix(self) -> &'static str {
        match self {
            Side::Left => "L",
            Side::Right => "R",
        }
    }
}

/// Everything about a synthetic frame except the subject's shape.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneOptions {
    pub camera: PinholeCamera,
    /// Distance from the camera to the bed's top surface, metres.
    pub bed_distance_m: f64,
    /// Largest random turn of the subject about the camera axis, radians.
    pub max_turn_rad: f64,
    /// Standard deviation of each random joint-rotation component, radians.
    pub pose_sigma_rad: f64,
    /// Amplitude of the per-vertex shape noise, metres (see `noise::shape_noise`).
    pub shape_noise_m: f64,
    /// Standard deviation of the Gaussian depth noise, metres.
    pub depth_sigma_m: f64,
    /// Share of the depth pixels to remove, in `[0, 0.9]`.
    pub missing_depth: f64,
    /// Standard deviation of the 2D keypoint detector's error, pixels.
    pub keypoint_pixel_sigma: f64,
    /// Standard deviation of the noise added to each 3D keypoint coordinate, metres.
    pub keypoint_sigma_m: f64,
    /// The arm hidden under an occluder, if any.
    pub occlude_arm: Option<Side>,
    /// Seed of every random draw of the frame.
    pub seed: u64,
}

impl Default for SceneOptions {
    /// A clean 320 x 480 portrait frame (70° vertical field of view) of a subject 1.9 m
    /// below the camera, with 3 mm shape noise and 1 mm depth noise; seed 0.
    fn default() -> Self {
        SceneOptions {
            camera: default_camera(),
            bed_distance_m: 1.9,
            max_turn_rad: 0.15,
            pose_sigma_rad: 0.06,
            shape_noise_m: 0.003,
            depth_sigma_m: 0.001,
            missing_depth: 0.0,
            keypoint_pixel_sigma: 0.0,
            keypoint_sigma_m: 0.0,
            occlude_arm: None,
            seed: 0,
        }
    }
}

/// The default camera: 320 x 480 pixels, 70° vertical field of view
/// ([`PinholeCamera::default`]).
pub fn default_camera() -> PinholeCamera {
    PinholeCamera::default()
}

impl SceneOptions {
    /// The "hard" condition of the recovery study: 10 mm keypoint noise, 2 px detector
    /// noise, 20 % missing depth, 3 mm depth noise and the left arm occluded.
    pub fn hard(seed: u64) -> Self {
        SceneOptions {
            depth_sigma_m: 0.003,
            missing_depth: 0.2,
            keypoint_pixel_sigma: 2.0,
            keypoint_sigma_m: 0.010,
            occlude_arm: Some(Side::Left),
            seed,
            ..SceneOptions::default()
        }
    }

    /// Checks the ranges.
    pub fn check(&self) -> Result<(), SynthError> {
        let nonneg = [
            ("max_turn_rad", self.max_turn_rad),
            ("pose_sigma_rad", self.pose_sigma_rad),
            ("shape_noise_m", self.shape_noise_m),
            ("depth_sigma_m", self.depth_sigma_m),
            ("keypoint_pixel_sigma", self.keypoint_pixel_sigma),
            ("keypoint_sigma_m", self.keypoint_sigma_m),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SynthError::Options(format!(
                    "{name} = {v} must be finite and >= 0"
                )));
            }
        }
        if !(self.bed_distance_m.is_finite() && (0.5..=5.0).contains(&self.bed_distance_m)) {
            return Err(SynthError::Options(format!(
                "bed_distance_m = {} must lie in [0.5, 5]",
                self.bed_distance_m
            )));
        }
        if !(0.0..=0.9).contains(&self.missing_depth) {
            return Err(SynthError::Options(format!(
                "missing_depth = {} must lie in [0, 0.9]",
                self.missing_depth
            )));
        }
        Ok(())
    }
}

/// Joints given a random rotation, with the scale of their standard deviation.
pub(super) const JITTERED_JOINTS: &[(&str, f64)] = &[
    ("spine05", 0.5),
    ("spine04", 0.5),
    ("spine03", 1.0),
    ("spine02", 0.5),
    ("spine01", 0.5),
    ("neck01", 1.0),
    ("clavicle.L", 0.5),
    ("clavicle.R", 0.5),
    ("upperarm01.L", 1.5),
    ("upperarm01.R", 1.5),
    ("lowerarm01.L", 2.0),
    ("lowerarm01.R", 2.0),
    ("upperleg01.L", 1.0),
    ("upperleg01.R", 1.0),
    ("lowerleg01.L", 1.0),
    ("lowerleg01.R", 1.0),
    ("foot.L", 1.0),
    ("foot.R", 1.0),
];

/// Model (`body` axes) to `camera` rotation of a supine subject, turned by `turn_rad` about
/// the camera axis.
pub fn supine_rotation(turn_rad: f64) -> UnitQuaternion<f64> {
    // Columns: the images of body x (left), y (superior) and z (anterior).
    let base = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        1.0, 0.0, 0.0, //
        0.0, -1.0, 0.0, //
        0.0, 0.0, -1.0,
    ));
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn_rad)
        * UnitQuaternion::from_rotation_matrix(&base)
}

/// A random joint rotation vector of standard deviation `sigma` per component.
pub(super) fn jitter(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(
        super::noise::gaussian(rng),
        super::noise::gaussian(rng),
        super::noise::gaussian(rng),
    ) * sigma
}

/// A uniform draw in `[-max, max]`.
pub(super) fn symmetric(rng: &mut ChaCha8Rng, max: f64) -> f64 {
    if max > 0.0 {
        rng.random_range(-max..=max)
    } else {
        0.0
    }
}
