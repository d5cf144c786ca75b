//! ROS 2 interop: the ROS 2 messages SAMe exchanges through `zenoh-bridge-ros2dds`, in CDR
//! with the 4-byte encapsulation header (`00 01 00 00`, CDR little-endian; big-endian
//! payloads, `00 00 00 00`, are read too).
//!
//! Out: `geometry_msgs/msg/PoseArray`. In: `sensor_msgs/msg/Image` and
//! `sensor_msgs/msg/CameraInfo`.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::geometry::Pose as SamePose;

/// Why a CDR payload could not be read or written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload of {0} bytes is shorter than the 4-byte encapsulation header")]
    TooShort(usize),
    #[error(
        "unsupported CDR encapsulation {0:02x} {1:02x} (expected CDR_BE 00 00 or CDR_LE 00 01)"
    )]
    Encapsulation(u8, u8),
    #[error("CDR {type_name}: {message}")]
    Codec {
        type_name: &'static str,
        message: String,
    },
    #[error("CDR {type_name}: {extra} trailing bytes after the message")]
    Trailing {
        type_name: &'static str,
        extra: usize,
    },
    #[error("CDR {type_name}: field `{field}`: {message}")]
    Invalid {
        type_name: &'static str,
        field: &'static str,
        message: String,
    },
}

/// A ROS 2 message type with its fully qualified name.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// For example `geometry_msgs/msg/PoseArray`.
    const TYPE_NAME: &'static str;
    /// Checks invariants that CDR itself cannot express.
    fn check(&self) -> Result<(), CdrError> {
        Ok(())
    }
}

/// Encodes a ROS 2 message as little-endian CDR with its encapsulation header.
pub fn encode<T: RosMessage>(msg: &T) -> Result<Vec<u8>, CdrError> {
    msg.check()?;
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg).map_err(|e| CdrError::Codec {
        type_name: T::TYPE_NAME,
        message: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a CDR payload with its encapsulation header. Never panics.
pub fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort(bytes.len()));
    }
    let body = &bytes[4..];
    let codec = |e: cdr_encoding::Error| CdrError::Codec {
        type_name: T::TYPE_NAME,
        message: e.to_string(),
    };
    let (msg, used) = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, LittleEndian>(body).map_err(codec)?,
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, BigEndian>(body).map_err(codec)?,
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    };
    // CDR pads a message to a multiple of 4 bytes; anything beyond that is not ours.
    let extra = body.len().saturating_sub(used);
    if extra >= 4 {
        return Err(CdrError::Trailing {
            type_name: T::TYPE_NAME,
            extra,
        });
    }
    msg.check()?;
    Ok(msg)
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the Unix epoch (saturating at the ROS 2 range).
    pub fn from_ns(ns: u64) -> Self {
        let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
        Self {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the Unix epoch (0 for negative times).
    pub fn to_ns(self) -> u64 {
        u64::try_from(self.sec).unwrap_or(0) * 1_000_000_000 + u64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`, `(x, y, z, w)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

impl From<&SamePose> for Pose {
    fn from(p: &SamePose) -> Self {
        let o = p.orientation;
        Pose {
            position: Point {
                x: p.position[0],
                y: p.position[1],
                z: p.position[2],
            },
            orientation: Quaternion {
                x: o.x,
                y: o.y,
                z: o.z,
                w: o.w,
            },
        }
    }
}

impl From<&Pose> for SamePose {
    fn from(p: &Pose) -> Self {
        let o = p.orientation;
        SamePose {
            position: [p.position.x, p.position.y, p.position.z],
            orientation: crate::Quaternion {
                x: o.x,
                y: o.y,
                z: o.z,
                w: o.w,
            },
        }
    }
}

/// `geometry_msgs/msg/PoseArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseArray {
    pub header: Header,
    pub poses: Vec<Pose>,
}

impl RosMessage for PoseArray {
    const TYPE_NAME: &'static str = "geometry_msgs/msg/PoseArray";
}

/// `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    /// ROS encoding: `rgb8`, `bgr8`, `mono8`, `16UC1` (mm), `32FC1` (m).
    pub encoding: String,
    pub is_bigendian: u8,
    /// Row length in bytes.
    pub step: u32,
    pub data: Vec<u8>,
}

impl Image {
    /// Bytes per pixel of the encodings SAMe reads.
    pub fn bytes_per_pixel(&self) -> Option<u32> {
        Some(match self.encoding.as_str() {
            "rgb8" | "bgr8" => 3,
            "rgba8" | "bgra8" | "32FC1" => 4,
            "mono8" | "8UC1" => 1,
            "16UC1" | "mono16" => 2,
            _ => return None,
        })
    }
}

impl RosMessage for Image {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/Image";
    fn check(&self) -> Result<(), CdrError> {
        let invalid = |field, message: String| CdrError::Invalid {
            type_name: Self::TYPE_NAME,
            field,
            message,
        };
        let bpp = self.bytes_per_pixel().ok_or_else(|| {
            invalid(
                "encoding",
                format!("unsupported encoding `{}`", self.encoding),
            )
        })?;
        let min_step = u64::from(self.width) * u64::from(bpp);
        if u64::from(self.step) < min_step {
            return Err(invalid(
                "step",
                format!("{} is less than width x {bpp} = {min_step}", self.step),
            ));
        }
        let expected = u64::from(self.step) * u64::from(self.height);
        if self.data.len() as u64 != expected {
            return Err(invalid(
                "data",
                format!(
                    "{} bytes, expected step x height = {expected}",
                    self.data.len()
                ),
            ));
        }
        Ok(())
    }
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    /// Row-major 3x3 intrinsic matrix.
    pub k: [f64; 9],
    pub r: [f64; 9],
    /// Row-major 3x4 projection matrix.
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}

impl CameraInfo {
    /// The pinhole intrinsics, for SAMe's [`crate::Intrinsics`].
    pub fn intrinsics(&self) -> crate::Intrinsics {
        crate::Intrinsics {
            width: self.width,
            height: self.height,
            fx: self.k[0],
            fy: self.k[4],
            cx: self.k[2],
            cy: self.k[5],
        }
    }
}

impl RosMessage for CameraInfo {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/CameraInfo";
    fn check(&self) -> Result<(), CdrError> {
        if self
            .k
            .iter()
            .chain(&self.r)
            .chain(&self.p)
            .chain(&self.d)
            .any(|x| !x.is_finite())
        {
            return Err(CdrError::Invalid {
                type_name: Self::TYPE_NAME,
                field: "k",
                message: "camera matrices must be finite".into(),
            });
        }
        Ok(())
    }
}
