//! PNG files of a synthetic frame: 16-bit grey depth in millimetres (0 = missing, as ROS
//! `16UC1`), 8-bit RGB colour and the 8-bit label mask ([`PixelLabel::code`]).

use std::io::BufWriter;
use std::path::Path;

use super::SynthError;

fn write(
    path: &Path,
    width: u32,
    height: u32,
    colour: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), SynthError> {
    let file = std::fs::File::create(path).map_err(|e| SynthError::file(path, e))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(colour);
    encoder.set_depth(depth);
    let mut writer = encoder
        .write_header()
        .map_err(|e| SynthError::file(path, e))?;
    writer
        .write_image_data(data)
        .map_err(|e| SynthError::file(path, e))?;
    writer.finish().map_err(|e| SynthError::file(path, e))
}

/// Writes a 16-bit grey PNG of depth in millimetres (PNG stores 16-bit samples big-endian).
pub fn write_depth_mm(
    path: &Path,
    width: u32,
    height: u32,
    depth_mm: &[u16],
) -> Result<(), SynthError> {
    let data: Vec<u8> = depth_mm.iter().flat_map(|d| d.to_be_bytes()).collect();
    write(
        path,
        width,
        height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &data,
    )
}

/// Writes an 8-bit RGB PNG.
pub fn write_rgb(path: &Path, width: u32, height: u32, rgb: &[[u8; 3]]) -> Result<(), SynthError> {
    let data: Vec<u8> = rgb.iter().flatten().copied().collect();
    write(
        path,
        width,
        height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &data,
    )
}

/// Writes an 8-bit grey PNG.
pub fn write_grey(path: &Path, width: u32, height: u32, grey: &[u8]) -> Result<(), SynthError> {
    write(
        path,
        width,
        height,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        grey,
    )
}

/// Reads a 16-bit grey depth PNG written by [`write_depth_mm`]: `(width, height, depth_mm)`,
/// within the default [`crate::camera::png::Limits`].
pub fn read_depth_mm(path: &Path) -> Result<(u32, u32, Vec<u16>), SynthError> {
    use crate::camera::png::{Limits, PngImage, decode};
    let bytes = std::fs::read(path).map_err(|e| SynthError::file(path, e))?;
    match decode(&bytes, &Limits::default()).map_err(|e| SynthError::file(path, e))? {
        PngImage::Grey16 {
            width,
            height,
            data,
        } => Ok((width, height, data)),
        PngImage::Rgb8 { .. } => Err(SynthError::file(
            path,
            "expected 16-bit grey, found 8-bit colour",
        )),
    }
}
