//! The images of a received [`CameraFrame`]: colour (raw `rgb8`, `bgr8`, `mono8` or PNG) and
//! depth (raw `depth16_mm`, `depth32f_m` or 16-bit millimetre PNG), checked against each
//! other and the intrinsics. A PNG's header is checked against the intrinsics (and the pixel
//! cap) before its pixels are decoded ([`png::Limits::for_intrinsics`]).

use same_schemas::{CameraFrame, ImageData, ImageFormat, Intrinsics, PixelEncoding, Validate};

use super::CameraError;
use super::image::{RgbImage, decode_png};
use super::png::{self, Limits, PngImage};
use super::rgbd::DepthImage;

fn unsupported(what: &str, storage: &ImageData) -> CameraError {
    CameraError::Unsupported(match storage {
        ImageData::Reference { .. } => {
            format!("{what}: a blob reference must be resolved to bytes before observing")
        }
        _ => format!("{what}: JPEG is not read (send raw pixels or PNG)"),
    })
}

/// The size of a raw image, once its byte count fits it; else the error `kind` makes of
/// the mismatch.
fn raw_size(
    encoding: PixelEncoding,
    width: u32,
    height: u32,
    bytes: &[u8],
    kind: fn(String) -> CameraError,
) -> Result<(usize, usize), CameraError> {
    let (w, h) = (width as usize, height as usize);
    let need = w * h * encoding.bytes_per_pixel();
    if bytes.len() != need {
        return Err(kind(format!(
            "{} bytes for {w}x{h} {encoding:?} (expected {need})",
            bytes.len()
        )));
    }
    Ok((w, h))
}

/// The colour image of `data`; a PNG is decoded within `limits`.
pub fn colour(data: &ImageData, limits: &Limits) -> Result<RgbImage, CameraError> {
    match data {
        ImageData::Raw {
            encoding,
            width,
            height,
            data,
        } => {
            let (w, h) = raw_size(*encoding, *width, *height, &data.0, CameraError::Image)?;
            let rgb = match encoding {
                PixelEncoding::Rgb8 => data.0.clone(),
                PixelEncoding::Bgr8 => data
                    .0
                    .chunks_exact(3)
                    .flat_map(|p| [p[2], p[1], p[0]])
                    .collect(),
                PixelEncoding::Mono8 => data.0.iter().flat_map(|&g| [g, g, g]).collect(),
                other => {
                    return Err(CameraError::Image(format!(
                        "the colour image has the depth encoding {other:?}"
                    )));
                }
            };
            RgbImage::new(w, h, rgb)
        }
        ImageData::Compressed {
            format: ImageFormat::Png,
            data,
        } => decode_png(&data.0, limits),
        other => Err(unsupported("colour image", other)),
    }
}

/// The depth image of `data`; a PNG is decoded within `limits`.
pub fn depth(data: &ImageData, limits: &Limits) -> Result<DepthImage, CameraError> {
    match data {
        ImageData::Raw {
            encoding,
            width,
            height,
            data,
        } => {
            let (w, h) = raw_size(*encoding, *width, *height, &data.0, CameraError::Depth)?;
            match encoding {
                PixelEncoding::Depth16Mm => {
                    let mm: Vec<u16> = data
                        .0
                        .chunks_exact(2)
                        .map(|c| u16::from_le_bytes([c[0], c[1]]))
                        .collect();
                    DepthImage::from_millimetres(w, h, &mm)
                }
                PixelEncoding::Depth32fM => {
                    let m: Vec<f32> = data
                        .0
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect();
                    DepthImage::from_metres(w, h, &m)
                }
                other => Err(CameraError::Depth(format!(
                    "the depth image has the colour encoding {other:?}"
                ))),
            }
        }
        ImageData::Compressed {
            format: ImageFormat::Png,
            data,
        } => depth_png(&data.0, limits),
        other => Err(unsupported("depth image", other)),
    }
}

/// A 16-bit grey PNG of millimetres as depth, decoded within `limits`.
pub fn depth_png(bytes: &[u8], limits: &Limits) -> Result<DepthImage, CameraError> {
    let png_err = |source| CameraError::Png {
        image: "depth",
        source,
    };
    match png::decode(bytes, limits).map_err(png_err)? {
        PngImage::Grey16 {
            width,
            height,
            data,
        } => DepthImage::from_millimetres(width as usize, height as usize, &data),
        PngImage::Rgb8 { .. } => Err(CameraError::Depth(
            "an 8-bit PNG is not depth (16-bit grey millimetres expected)".into(),
        )),
    }
}

/// Checks the intrinsics and that both images have their size.
pub fn check_sizes(rgb: &RgbImage, depth: &DepthImage, k: &Intrinsics) -> Result<(), CameraError> {
    k.validate()
        .map_err(|e| CameraError::Intrinsics(e.to_string()))?;
    let kk = (k.width as usize, k.height as usize);
    let c = (rgb.width(), rgb.height());
    let d = (depth.width(), depth.height());
    if c != d || c != kk {
        return Err(CameraError::SizeMismatch(format!(
            "colour {}x{}, depth {}x{}, intrinsics {}x{}",
            c.0, c.1, d.0, d.1, kk.0, kk.1
        )));
    }
    Ok(())
}

/// The colour and depth images of `frame`, checked: the intrinsics first, then each image's
/// size against them (a PNG's on its header, before decoding).
pub fn images(frame: &CameraFrame) -> Result<(RgbImage, DepthImage), CameraError> {
    frame
        .intrinsics
        .validate()
        .map_err(|e| CameraError::Intrinsics(e.to_string()))?;
    let limits = Limits::for_intrinsics(&frame.intrinsics);
    let rgb = colour(&frame.rgb, &limits)?;
    let depth = depth(&frame.depth, &limits)?;
    check_sizes(&rgb, &depth, &frame.intrinsics)?;
    Ok((rgb, depth))
}
