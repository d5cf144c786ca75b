//! `CameraFrame`: one registered RGB and depth frame from the bedside camera.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::bytes::Bytes;
use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::geometry::{BlobRef, Frame, Transform, expect_frame};
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

/// Pinhole intrinsics of the (depth-registered) colour camera, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Validate for Intrinsics {
    fn validate(&self) -> Result<(), ValidationError> {
        let pixels = self.width as usize * self.height as usize;
        if pixels == 0 {
            return Err(ValidationError::at("width", Violation::Empty));
        }
        validate::count(pixels, limits::MAX_IMAGE_PIXELS).map_err(|e| e.in_field("width"))?;
        validate::in_range(self.fx, 1.0, 1e5).map_err(|e| e.in_field("fx"))?;
        validate::in_range(self.fy, 1.0, 1e5).map_err(|e| e.in_field("fy"))?;
        validate::in_range(self.cx, 0.0, f64::from(self.width)).map_err(|e| e.in_field("cx"))?;
        validate::in_range(self.cy, 0.0, f64::from(self.height)).map_err(|e| e.in_field("cy"))
    }
}

/// Pixel layout of raw image data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PixelEncoding {
    Rgb8,
    Bgr8,
    Mono8,
    /// Depth, unsigned 16-bit little-endian millimetres; 0 = missing (ROS `16UC1`).
    Depth16Mm,
    /// Depth, 32-bit little-endian float metres; NaN or 0 = missing (ROS `32FC1`).
    Depth32fM,
}

impl PixelEncoding {
    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelEncoding::Rgb8 | PixelEncoding::Bgr8 => 3,
            PixelEncoding::Mono8 => 1,
            PixelEncoding::Depth16Mm => 2,
            PixelEncoding::Depth32fM => 4,
        }
    }

    /// Whether the encoding holds depth.
    pub fn is_depth(self) -> bool {
        matches!(self, PixelEncoding::Depth16Mm | PixelEncoding::Depth32fM)
    }
}

/// Compressed image container formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ImageFormat {
    /// PNG (16-bit grey PNG for depth in millimetres).
    Png,
    Jpeg,
}

/// An image: inline raw pixels, inline compressed, or a reference to a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "storage", rename_all = "snake_case")]
pub enum ImageData {
    Raw {
        encoding: PixelEncoding,
        width: u32,
        height: u32,
        data: Bytes,
    },
    Compressed {
        format: ImageFormat,
        data: Bytes,
    },
    Reference {
        format: ImageFormat,
        blob: BlobRef,
    },
}

impl ImageData {
    fn validate_against(&self, k: &Intrinsics, depth: bool) -> Result<(), ValidationError> {
        match self {
            ImageData::Raw {
                encoding,
                width,
                height,
                data,
            } => {
                if encoding.is_depth() != depth {
                    return Err(ValidationError::at(
                        "encoding",
                        Violation::Other(if depth {
                            "the depth image needs a depth encoding".into()
                        } else {
                            "the colour image cannot use a depth encoding".into()
                        }),
                    ));
                }
                if (*width, *height) != (k.width, k.height) {
                    return Err(ValidationError::at(
                        "width",
                        Violation::Other(format!(
                            "image is {width}x{height} but the intrinsics are {}x{}",
                            k.width, k.height
                        )),
                    ));
                }
                let expected = *width as usize * *height as usize * encoding.bytes_per_pixel();
                if data.0.len() != expected {
                    return Err(ValidationError::at(
                        "data",
                        Violation::LengthMismatch {
                            found: data.0.len(),
                            expected,
                        },
                    ));
                }
                Ok(())
            }
            ImageData::Compressed { data, .. } => {
                if data.0.is_empty() {
                    return Err(ValidationError::at("data", Violation::Empty));
                }
                validate::count(data.0.len(), limits::MAX_IMAGE_BYTES)
                    .map_err(|e| e.in_field("data"))
            }
            ImageData::Reference { blob, .. } => blob.validate().map_err(|e| e.in_field("blob")),
        }
    }
}

/// A registered colour and depth frame from the bedside RGB-D camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CameraFrame {
    pub schema_version: u32,
    pub envelope: Envelope,
    /// Capture time, nanoseconds since the Unix epoch.
    pub capture_time_ns: u64,
    pub rgb: ImageData,
    /// Depth registered to the colour image (same intrinsics).
    pub depth: ImageData,
    pub intrinsics: Intrinsics,
    /// `camera` in `robot_base`, where the bed's extrinsics are known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_to_robot_base: Option<Transform>,
    /// True for rendered frames. Synthetic data is never patient data.
    pub synthetic: bool,
}

impl Validate for CameraFrame {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        self.intrinsics
            .validate()
            .map_err(|e| e.in_field("intrinsics"))?;
        self.rgb
            .validate_against(&self.intrinsics, false)
            .map_err(|e| e.in_field("rgb"))?;
        self.depth
            .validate_against(&self.intrinsics, true)
            .map_err(|e| e.in_field("depth"))?;
        if let Some(t) = &self.camera_to_robot_base {
            let at = |e: ValidationError| e.in_field("camera_to_robot_base");
            t.validate().map_err(at)?;
            expect_frame(t.parent, Frame::RobotBase).map_err(|e| at(e.in_field("parent")))?;
            expect_frame(t.child, Frame::Camera).map_err(|e| at(e.in_field("child")))?;
        }
        Ok(())
    }
}
