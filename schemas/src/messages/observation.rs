//! `BodyObservation`: what the bedside camera (or a CT skin) shows of the patient's body.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::geometry::{Frame, Mesh, Vec3, expect_frame};
use crate::ids::MessageId;
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

macro_rules! keypoint_names {
    ($($v:ident => $s:literal),* $(,)?) => {
        /// Body landmark names: the 33 BlazePose landmarks in their model order, then the
        /// extra skeletal keypoints of the paper's geometry-derived keypoint table.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema)]
        #[serde(rename_all = "snake_case")]
        pub enum KeypointName { $($v,)* }

        impl KeypointName {
            /// Every name, BlazePose order first.
            pub const ALL: &'static [KeypointName] = &[$(KeypointName::$v,)*];

            /// The snake_case name.
            pub fn as_str(self) -> &'static str {
                match self { $(KeypointName::$v => $s,)* }
            }
        }
    };
}

keypoint_names! {
    Nose => "nose",
    LeftEyeInner => "left_eye_inner",
    LeftEye => "left_eye",
    LeftEyeOuter => "left_eye_outer",
    RightEyeInner => "right_eye_inner",
    RightEye => "right_eye",
    RightEyeOuter => "right_eye_outer",
    LeftEar => "left_ear",
    RightEar => "right_ear",
    MouthLeft => "mouth_left",
    MouthRight => "mouth_right",
    LeftShoulder => "left_shoulder",
    RightShoulder => "right_shoulder",
    LeftElbow => "left_elbow",
    RightElbow => "right_elbow",
    LeftWrist => "left_wrist",
    RightWrist => "right_wrist",
    LeftPinky => "left_pinky",
    RightPinky => "right_pinky",
    LeftIndex => "left_index",
    RightIndex => "right_index",
    LeftThumb => "left_thumb",
    RightThumb => "right_thumb",
    LeftHip => "left_hip",
    RightHip => "right_hip",
    LeftKnee => "left_knee",
    RightKnee => "right_knee",
    LeftAnkle => "left_ankle",
    RightAnkle => "right_ankle",
    LeftHeel => "left_heel",
    RightHeel => "right_heel",
    LeftFootIndex => "left_foot_index",
    RightFootIndex => "right_foot_index",
    MidHip => "mid_hip",
    Neck => "neck",
    LeftBigToe => "left_big_toe",
    RightBigToe => "right_big_toe",
    LeftSmallToe => "left_small_toe",
    RightSmallToe => "right_small_toe",
}

impl KeypointName {
    /// The 33 BlazePose landmarks, in the model's output order.
    pub fn blazepose() -> &'static [KeypointName] {
        &Self::ALL[..33]
    }
}

/// A 2D keypoint in image pixels (`u` right, `v` down) with a confidence in `[0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Keypoint2d {
    pub name: KeypointName,
    pub uv: [f64; 2],
    pub confidence: f64,
}

/// How a 3D keypoint's depth was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DepthStatus {
    /// Measured depth, consistent with its neighbourhood.
    Measured,
    /// No depth at the keypoint; the position is estimated.
    Missing,
    /// Depth disagrees with the neighbourhood (an occluder or an edge); estimated.
    Inconsistent,
    /// The keypoint comes from geometry (a CT or a rendered model), not a depth image.
    Geometric,
}

/// A 3D keypoint in the observation's frame, metres, with a confidence in `[0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Keypoint3d {
    pub name: KeypointName,
    pub position: Vec3,
    pub confidence: f64,
    pub depth: DepthStatus,
}

/// The observed skin surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum SkinSurface {
    /// A triangle mesh with outward normals.
    Mesh { mesh: Mesh },
    /// An organized point cloud, row-major `width x height`, `null` where there is no point.
    OrganizedCloud {
        width: u32,
        height: u32,
        points: Vec<Option<[f32; 3]>>,
    },
}

/// Where an observation came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObservationSource {
    /// A live RGB-D camera frame.
    Camera,
    /// A frame rendered from the body model. Synthetic.
    Synthetic,
    /// A skin surface segmented from a CT (a cohort subject or phantom).
    CtSkin,
    /// A skin mesh file given on the command line.
    MeshFile,
}

/// What is seen of the patient: named keypoints and the skin surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BodyObservation {
    pub schema_version: u32,
    pub envelope: Envelope,
    /// `camera` for a camera observation, else `world` (the skin mesh's frame).
    pub frame: Frame,
    pub source: ObservationSource,
    /// The `CameraFrame` it was computed from, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_message: Option<MessageId>,
    /// Image size `[width, height]` in pixels, when there are 2D keypoints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_size: Option<[u32; 2]>,
    #[serde(default)]
    pub keypoints_2d: Vec<Keypoint2d>,
    #[serde(default)]
    pub keypoints_3d: Vec<Keypoint3d>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin: Option<SkinSurface>,
    /// True for rendered or generated observations. Synthetic data is never patient data.
    pub synthetic: bool,
}

fn unique_names(names: impl Iterator<Item = KeypointName>) -> Result<(), ValidationError> {
    let mut seen = std::collections::BTreeSet::new();
    for (i, n) in names.enumerate() {
        if !seen.insert(n) {
            return Err(ValidationError::at(
                "name",
                Violation::Other(format!("keypoint `{}` appears twice", n.as_str())),
            )
            .in_index(i));
        }
    }
    Ok(())
}

impl Validate for Keypoint2d {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::finite_all(&self.uv).map_err(|e| e.in_field("uv"))?;
        validate::in_range(self.confidence, 0.0, 1.0).map_err(|e| e.in_field("confidence"))
    }
}

impl Validate for Keypoint3d {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::point(&self.position).map_err(|e| e.in_field("position"))?;
        validate::in_range(self.confidence, 0.0, 1.0).map_err(|e| e.in_field("confidence"))
    }
}

impl Validate for BodyObservation {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        if !matches!(self.frame, Frame::Camera | Frame::World) {
            return Err(ValidationError::at(
                "frame",
                Violation::Other("an observation is in `camera` or `world`".into()),
            ));
        }
        validate::each(&self.keypoints_2d, limits::MAX_KEYPOINTS)
            .map_err(|e| e.in_field("keypoints_2d"))?;
        unique_names(self.keypoints_2d.iter().map(|k| k.name))
            .map_err(|e| e.in_field("keypoints_2d"))?;
        validate::each(&self.keypoints_3d, limits::MAX_KEYPOINTS)
            .map_err(|e| e.in_field("keypoints_3d"))?;
        unique_names(self.keypoints_3d.iter().map(|k| k.name))
            .map_err(|e| e.in_field("keypoints_3d"))?;
        match &self.skin {
            None => {}
            Some(SkinSurface::Mesh { mesh }) => {
                let at = |e: ValidationError| e.in_field("mesh").in_field("skin");
                mesh.validate().map_err(at)?;
                expect_frame(mesh.frame, self.frame).map_err(|e| at(e.in_field("frame")))?;
            }
            Some(SkinSurface::OrganizedCloud {
                width,
                height,
                points,
            }) => {
                let at = |e: ValidationError| e.in_field("skin");
                let expected = *width as usize * *height as usize;
                validate::count(expected, limits::MAX_IMAGE_PIXELS)
                    .map_err(|e| at(e.in_field("width")))?;
                if points.len() != expected {
                    return Err(at(ValidationError::at(
                        "points",
                        Violation::LengthMismatch {
                            found: points.len(),
                            expected,
                        },
                    )));
                }
                for (i, p) in points.iter().enumerate() {
                    if let Some(p) = p {
                        validate::point(&p.map(f64::from))
                            .map_err(|e| at(e.in_index(i).in_field("points")))?;
                    }
                }
            }
        }
        if self.keypoints_3d.is_empty() && self.skin.is_none() {
            return Err(ValidationError::at(
                "keypoints_3d",
                Violation::Other("an observation needs 3D keypoints or a skin surface".into()),
            ));
        }
        Ok(())
    }
}
