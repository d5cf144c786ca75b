//! PNG decoding of camera images (the live [`CameraFrame`] path, `same observe`), bounded
//! before allocation: the header's dimensions are checked against [`Limits`] (the frame's
//! intrinsics and a pixel cap) before the pixel buffer is allocated or any image data is
//! inflated.
//!
//! [`CameraFrame`]: same_schemas::CameraFrame

use same_schemas::Intrinsics;
use same_schemas::limits::MAX_IMAGE_PIXELS;

/// What a PNG may claim before a byte of its pixels is decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Most pixels (`width · height`) decoded; [`MAX_IMAGE_PIXELS`] by default.
    pub max_pixels: u64,
    /// The exact `(width, height)` the image must have, pixels, when it is known (a frame's
    /// intrinsics); `None` accepts any size within `max_pixels`.
    pub size: Option<(u32, u32)>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_pixels: MAX_IMAGE_PIXELS as u64,
            size: None,
        }
    }
}

impl Limits {
    /// The limits of an image of a frame with intrinsics `k`: exactly `k.width x k.height`.
    pub fn for_intrinsics(k: &Intrinsics) -> Self {
        Limits {
            size: Some((k.width, k.height)),
            ..Limits::default()
        }
    }

    /// Bytes the `png` decoder may allocate besides the output (rows, ancillary chunks): eight
    /// bytes a pixel (16-bit RGBA), at least 1 MiB.
    fn decoder_bytes(&self) -> usize {
        usize::try_from(self.max_pixels.saturating_mul(8))
            .unwrap_or(usize::MAX)
            .max(1 << 20)
    }

    /// Checks a header's dimensions.
    fn check(&self, width: u32, height: u32) -> Result<(), PngError> {
        let pixels = u64::from(width) * u64::from(height);
        if pixels > self.max_pixels {
            return Err(PngError::TooLarge {
                width,
                height,
                max_pixels: self.max_pixels,
            });
        }
        if let Some((w, h)) = self.size
            && (w, h) != (width, height)
        {
            return Err(PngError::SizeMismatch {
                width,
                height,
                expected_width: w,
                expected_height: h,
            });
        }
        Ok(())
    }
}

/// Why PNG bytes were not decoded.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// The header claims more pixels than [`Limits::max_pixels`].
    #[error("the PNG header claims {width}x{height} pixels, more than the {max_pixels} allowed")]
    TooLarge {
        width: u32,
        height: u32,
        max_pixels: u64,
    },
    /// The header's size is not the one the frame's intrinsics give.
    #[error(
        "the PNG header claims {width}x{height} pixels; the intrinsics give {expected_width}x{expected_height}"
    )]
    SizeMismatch {
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
    /// The bytes are not a valid PNG.
    #[error("invalid PNG: {0}")]
    Decode(#[from] png::DecodingError),
    /// A valid PNG in a layout this reader does not take.
    #[error("{0}")]
    Layout(String),
}

/// A decoded PNG: 8-bit colour (grey, grey + alpha and RGBA converted to RGB) or 16-bit grey.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PngImage {
    Rgb8 {
        width: u32,
        height: u32,
        data: Vec<u8>,
    },
    Grey16 {
        width: u32,
        height: u32,
        data: Vec<u16>,
    },
}

/// Decodes PNG bytes into 8-bit RGB or 16-bit grey within `limits`; other layouts are an
/// error naming them.
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<PngImage, PngError> {
    let mut decoder = png::Decoder::new_with_limits(
        std::io::Cursor::new(bytes),
        png::Limits {
            bytes: limits.decoder_bytes(),
        },
    );
    decoder.set_transformations(png::Transformations::EXPAND);
    let header = decoder.read_header_info()?;
    limits.check(header.width, header.height)?;
    let mut reader = decoder.read_info()?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| PngError::Layout("image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf)?;
    let (width, height) = (info.width, info.height);
    let buf = &buf[..info.buffer_size()];
    let eight = |channels: usize| -> Vec<u8> {
        buf.chunks_exact(channels)
            .flat_map(|p| match channels {
                1 | 2 => [p[0], p[0], p[0]],
                _ => [p[0], p[1], p[2]],
            })
            .collect()
    };
    match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Sixteen) => Ok(PngImage::Grey16 {
            width,
            height,
            data: buf
                .chunks_exact(2)
                .map(|c| u16::from_be_bytes([c[0], c[1]]))
                .collect(),
        }),
        (colour, png::BitDepth::Eight) => {
            let channels = match colour {
                png::ColorType::Grayscale => 1,
                png::ColorType::GrayscaleAlpha => 2,
                png::ColorType::Rgb => 3,
                png::ColorType::Rgba => 4,
                png::ColorType::Indexed => {
                    return Err(PngError::Layout("indexed colour after expansion".into()));
                }
            };
            Ok(PngImage::Rgb8 {
                width,
                height,
                data: eight(channels),
            })
        }
        (colour, depth) => Err(PngError::Layout(format!(
            "{colour:?} {depth:?} PNG; 8-bit colour or 16-bit grey expected"
        ))),
    }
}
