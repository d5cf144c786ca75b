//! The synthetic frame: images, intrinsics, keypoints, skin and the ground truth, with its
//! conversions to the wire types.

use nalgebra::Point3;
use same_schemas::{
    BodyObservation, Bytes, CameraFrame, Envelope, Frame, ImageData, Intrinsics, Keypoint2d,
    Keypoint3d, MacroParameters, ObservationSource, PixelEncoding, SCHEMA_VERSION, SkinSurface,
};

use super::raycast::PixelLabel;
use crate::body::Pose;

/// The true body of a synthetic frame, `camera`.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    /// Macro parameters the body was shaped with.
    pub macros: MacroParameters,
    /// The effective weight (beyond `[0, 1]` where extrapolated).
    pub effective_weight: f64,
    /// Stature (m) and BMI (kg/m²) of the rest body.
    pub height_m: f64,
    pub bmi: f64,
    /// The pose (placement model → `camera` and joint rotations).
    pub pose: Pose,
    /// Posed joint heads before the shape noise, metres, in the model's joint order.
    pub joint_heads: Vec<Point3<f64>>,
    /// Posed skin after the shape noise, metres (the surface that was rendered).
    pub skin: Vec<Point3<f64>>,
}

/// A rendered RGB-D frame. Synthetic: every image and point here is rendered from the body
/// model, never measured on a person.
///
/// Images are row-major, `intrinsics.width` by `intrinsics.height`, registered to each other
/// (one camera). Everything geometric is in `camera`, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticFrame {
    pub intrinsics: Intrinsics,
    /// Depth `z`, millimetres; 0 = no depth.
    pub depth_mm: Vec<u16>,
    /// sRGB colour.
    pub rgb: Vec<[u8; 3]>,
    /// What each pixel shows (the segmentation mask: [`PixelLabel::Body`] is the subject).
    pub mask: Vec<PixelLabel>,
    pub keypoints_2d: Vec<Keypoint2d>,
    pub keypoints_3d: Vec<Keypoint3d>,
    /// The subject's measured skin: one point per body pixel with depth, `None` elsewhere.
    pub skin_points: Vec<Option<Point3<f64>>>,
    pub truth: GroundTruth,
}

impl SyntheticFrame {
    /// The skin as the wire organized cloud, row-major, `camera`.
    pub fn skin_cloud(&self) -> SkinSurface {
        SkinSurface::OrganizedCloud {
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            points: self
                .skin_points
                .iter()
                .map(|p| p.map(|p| [p.x as f32, p.y as f32, p.z as f32]))
                .collect(),
        }
    }

    /// The frame as a [`BodyObservation`] in `camera`: keypoints and the organized skin cloud,
    /// source `synthetic`, `synthetic: true`.
    pub fn to_observation(&self, envelope: Envelope) -> BodyObservation {
        BodyObservation {
            schema_version: SCHEMA_VERSION,
            envelope,
            frame: Frame::Camera,
            source: ObservationSource::Synthetic,
            camera_message: None,
            image_size: Some([self.intrinsics.width, self.intrinsics.height]),
            keypoints_2d: self.keypoints_2d.clone(),
            keypoints_3d: self.keypoints_3d.clone(),
            skin: Some(self.skin_cloud()),
            synthetic: true,
        }
    }

    /// The frame as a [`CameraFrame`] with raw `rgb8` and `depth16_mm` images, `synthetic: true`.
    pub fn to_camera_frame(&self, envelope: Envelope, capture_time_ns: u64) -> CameraFrame {
        let (width, height) = (self.intrinsics.width, self.intrinsics.height);
        CameraFrame {
            schema_version: SCHEMA_VERSION,
            envelope,
            capture_time_ns,
            rgb: ImageData::Raw {
                encoding: PixelEncoding::Rgb8,
                width,
                height,
                data: Bytes(self.rgb.iter().flatten().copied().collect()),
            },
            depth: ImageData::Raw {
                encoding: PixelEncoding::Depth16Mm,
                width,
                height,
                data: Bytes(self.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect()),
            },
            intrinsics: self.intrinsics,
            camera_to_robot_base: None,
            synthetic: true,
        }
    }

    /// Share of the body pixels that have depth.
    pub fn body_depth_coverage(&self) -> f64 {
        let body = self.mask.iter().filter(|l| **l == PixelLabel::Body).count();
        let with = self.skin_points.iter().filter(|p| p.is_some()).count();
        with as f64 / body.max(1) as f64
    }
}
