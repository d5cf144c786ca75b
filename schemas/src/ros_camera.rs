//! A ROS 2 RGB-D camera's messages (`sensor_msgs/msg/Image` colour and registered depth,
//! `sensor_msgs/msg/CameraInfo`) as one SAMe [`CameraFrame`].
//!
//! A ROS 2 camera driver publishes the three topics separately, and `zenoh-bridge-ros2dds`
//! carries each as CDR on its own key. [`camera_frame`] joins one colour image, the depth
//! image registered to it and the colour camera's info into a frame: rows are repacked to
//! drop the driver's row padding, big-endian pixels are swapped to SAMe's little-endian, and
//! the capture time is the colour image's header stamp. It rejects, naming the message and
//! the field, what SAMe cannot use: an unknown or swapped encoding, images whose size differs
//! from each other or from the camera info, and intrinsics that are not a pinhole camera.

use crate::cdr::{CameraInfo, Image};
use crate::{CameraFrame, Envelope, ImageData, PixelEncoding, SCHEMA_VERSION, Validate};

/// Which of the three ROS messages a [`RosCameraError`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RosCameraPart {
    Color,
    Depth,
    Info,
}

impl std::fmt::Display for RosCameraPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Color => "colour image",
            Self::Depth => "depth image",
            Self::Info => "camera info",
        })
    }
}

/// Why three ROS camera messages do not make a SAMe camera frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosCameraError {
    #[error("{part}: encoding `{encoding}` is not one SAMe reads here ({expected})")]
    Encoding {
        part: RosCameraPart,
        encoding: String,
        expected: &'static str,
    },
    #[error("{part} is {width}x{height} but the camera info says {info_width}x{info_height}")]
    Size {
        part: RosCameraPart,
        width: u32,
        height: u32,
        info_width: u32,
        info_height: u32,
    },
    #[error("{part}: field `{field}`: {message}")]
    Invalid {
        part: RosCameraPart,
        field: &'static str,
        message: String,
    },
}

/// The SAMe encoding of a ROS encoding, for the colour (`depth == false`) or depth image.
fn encoding(image: &Image, part: RosCameraPart) -> Result<PixelEncoding, RosCameraError> {
    let depth = part == RosCameraPart::Depth;
    let encoding = match (image.encoding.as_str(), depth) {
        ("rgb8", false) => PixelEncoding::Rgb8,
        ("bgr8", false) => PixelEncoding::Bgr8,
        ("mono8" | "8UC1", false) => PixelEncoding::Mono8,
        ("16UC1" | "mono16", true) => PixelEncoding::Depth16Mm,
        ("32FC1", true) => PixelEncoding::Depth32fM,
        _ => {
            return Err(RosCameraError::Encoding {
                part,
                encoding: image.encoding.clone(),
                expected: if depth {
                    "16UC1 (mm) or 32FC1 (m)"
                } else {
                    "rgb8, bgr8 or mono8"
                },
            });
        }
    };
    Ok(encoding)
}

/// The pixels of `image` as SAMe raw image data: rows without padding, little-endian.
fn image_data(image: &Image, part: RosCameraPart) -> Result<ImageData, RosCameraError> {
    let encoding = encoding(image, part)?;
    let bpp = encoding.bytes_per_pixel();
    let row = image.width as usize * bpp;
    let step = image.step as usize;
    let rows = image.height as usize;
    let invalid = |field, message: String| RosCameraError::Invalid {
        part,
        field,
        message,
    };
    if step < row {
        return Err(invalid(
            "step",
            format!("{step} is less than width x {bpp} = {row}"),
        ));
    }
    if image.data.len() != step * rows {
        return Err(invalid(
            "data",
            format!(
                "{} bytes, expected step x height = {}",
                image.data.len(),
                step * rows
            ),
        ));
    }
    let mut data = Vec::with_capacity(row * rows);
    for r in image.data.chunks_exact(step.max(1)).take(rows) {
        data.extend_from_slice(&r[..row]);
    }
    if image.is_bigendian != 0 && bpp > 1 {
        data.chunks_exact_mut(bpp).for_each(<[u8]>::reverse);
    }
    Ok(ImageData::Raw {
        encoding,
        width: image.width,
        height: image.height,
        data: crate::Bytes(data),
    })
}

/// One SAMe camera frame from a colour image, the depth image registered to it, and the
/// colour camera's info; in `envelope`, marked `synthetic` as the caller knows it to be.
pub fn camera_frame(
    envelope: Envelope,
    color: &Image,
    depth: &Image,
    info: &CameraInfo,
    synthetic: bool,
) -> Result<CameraFrame, RosCameraError> {
    for (part, image) in [(RosCameraPart::Color, color), (RosCameraPart::Depth, depth)] {
        if (image.width, image.height) != (info.width, info.height) {
            return Err(RosCameraError::Size {
                part,
                width: image.width,
                height: image.height,
                info_width: info.width,
                info_height: info.height,
            });
        }
    }
    let intrinsics = info.intrinsics();
    intrinsics.validate().map_err(|e| RosCameraError::Invalid {
        part: RosCameraPart::Info,
        field: "k",
        message: e.to_string(),
    })?;
    Ok(CameraFrame {
        schema_version: SCHEMA_VERSION,
        envelope,
        capture_time_ns: color.header.stamp.to_ns(),
        rgb: image_data(color, RosCameraPart::Color)?,
        depth: image_data(depth, RosCameraPart::Depth)?,
        intrinsics,
        camera_to_robot_base: None,
        synthetic,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::{Header, Time};

    fn info(width: u32, height: u32) -> CameraInfo {
        CameraInfo {
            width,
            height,
            k: [
                500.0,
                0.0,
                f64::from(width) / 2.0,
                0.0,
                500.0,
                f64::from(height) / 2.0,
                0.0,
                0.0,
                1.0,
            ],
            ..CameraInfo::default()
        }
    }

    fn image(encoding: &str, width: u32, height: u32, bpp: u32, pad: u32) -> Image {
        let step = width * bpp + pad;
        Image {
            header: Header {
                stamp: Time::from_ns(1_700_000_000_123_456_789),
                frame_id: "camera_color_optical_frame".into(),
            },
            width,
            height,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data: (0..step * height).map(|i| (i % 251) as u8).collect(),
        }
    }

    fn envelope() -> Envelope {
        Envelope::new(crate::examples::route(), crate::examples::producer())
    }

    #[test]
    fn padded_rows_are_repacked_and_the_frame_validates() {
        let color = image("rgb8", 4, 3, 3, 4);
        let depth = image("16UC1", 4, 3, 2, 0);
        let frame = camera_frame(envelope(), &color, &depth, &info(4, 3), false).expect("frame");
        frame.validate().expect("a valid camera frame");
        let ImageData::Raw { data, encoding, .. } = &frame.rgb else {
            panic!("raw colour")
        };
        assert_eq!(*encoding, PixelEncoding::Rgb8);
        assert_eq!(data.0.len(), 4 * 3 * 3);
        // Row 1 starts after row 0's 12 bytes and its 4 bytes of padding.
        assert_eq!(&data.0[12..24], &color.data[16..28]);
        assert_eq!(frame.capture_time_ns, 1_700_000_000_123_456_789);
    }

    #[test]
    fn big_endian_depth_is_swapped() {
        let color = image("mono8", 2, 1, 1, 0);
        let mut depth = image("16UC1", 2, 1, 2, 0);
        depth.is_bigendian = 1;
        depth.data = vec![0x03, 0xE8, 0x00, 0x01];
        let frame = camera_frame(envelope(), &color, &depth, &info(2, 1), true).expect("frame");
        let ImageData::Raw { data, .. } = &frame.depth else {
            panic!("raw depth")
        };
        assert_eq!(u16::from_le_bytes([data.0[0], data.0[1]]), 1000);
        assert_eq!(u16::from_le_bytes([data.0[2], data.0[3]]), 1);
    }

    #[test]
    fn mismatches_are_named() {
        let color = image("rgb8", 4, 3, 3, 0);
        let depth = image("16UC1", 4, 3, 2, 0);
        let swapped = camera_frame(envelope(), &depth, &color, &info(4, 3), false);
        assert!(matches!(
            swapped,
            Err(RosCameraError::Encoding {
                part: RosCameraPart::Color,
                ..
            })
        ));
        let small = camera_frame(
            envelope(),
            &color,
            &image("16UC1", 2, 3, 2, 0),
            &info(4, 3),
            false,
        );
        assert!(matches!(
            small,
            Err(RosCameraError::Size {
                part: RosCameraPart::Depth,
                width: 2,
                ..
            })
        ));
        let mut bad = info(4, 3);
        bad.k[0] = 0.0;
        let err = camera_frame(envelope(), &color, &depth, &bad, false).expect_err("fx = 0");
        assert!(err.to_string().contains("camera info"), "{err}");
        let mut short = color.clone();
        short.data.pop();
        let err = camera_frame(envelope(), &short, &depth, &info(4, 3), false).expect_err("short");
        assert!(
            matches!(err, RosCameraError::Invalid { field: "data", .. }),
            "{err}"
        );
    }
}
