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

/// Reads a 16-bit grey depth PNG written by [`write_depth_mm`]: `(width, height, depth_mm)`.
pub fn read_depth_mm(path: &Path) -> Result<(u32, u32, Vec<u16>), SynthError> {
    let file = std::fs::File::open(path).map_err(|e| SynthError::file(path, e))?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .map_err(|e| SynthError::file(path, e))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| SynthError::file(path, "image too large"))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| SynthError::file(path, e))?;
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
        return Err(SynthError::file(
            path,
            format!(
                "expected 16-bit grey, found {:?} {:?}",
                info.color_type, info.bit_depth
            ),
        ));
    }
    let data = buf[..info.buffer_size()]
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect();
    Ok((info.width, info.height, data))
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

/// Decodes PNG bytes into 8-bit RGB or 16-bit grey; other layouts are an error naming them.
pub fn decode(bytes: &[u8]) -> Result<PngImage, String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| "image too large".to_string())?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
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
                png::ColorType::Indexed => return Err("indexed colour after expansion".into()),
            };
            Ok(PngImage::Rgb8 {
                width,
                height,
                data: eight(channels),
            })
        }
        (colour, depth) => Err(format!(
            "{colour:?} {depth:?} PNG; 8-bit colour or 16-bit grey expected"
        )),
    }
}
