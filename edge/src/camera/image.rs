//! Colour images and the rotated-rectangle crop that feeds the models.
//!
//! Pixel `(u, v)` has its centre at image coordinates `(u, v)` (as [`PinholeCamera`] and
//! OpenCV). A crop maps its output pixel `(i, j)` of an `n x n` tensor to the image point
//! `centre + R(rotation) · ((i / n − ½) · width, (j / n − ½) · height)`: the crop's corners are
//! the rectangle's corners, as MediaPipe's `ImageToTensorCalculator` (OpenCV
//! `warpPerspective` from `boxPoints`) does it.
//!
//! [`PinholeCamera`]: crate::synth::PinholeCamera

use super::CameraError;
use super::png::{self, Limits, PngImage};

/// An 8-bit sRGB image, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl RgbImage {
    /// An image of `width x height` pixels from its RGB bytes.
    pub fn new(width: usize, height: usize, data: Vec<u8>) -> Result<Self, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::Image("the colour image is empty".into()));
        }
        if data.len() != width * height * 3 {
            return Err(CameraError::Image(format!(
                "{} bytes for a {width}x{height} RGB image (expected {})",
                data.len(),
                width * height * 3
            )));
        }
        Ok(RgbImage {
            width,
            height,
            data,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The RGB bytes.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The image's `n x n` nearest-neighbour resize (source index `⌊i · size / n⌋`) as model
    /// input, each byte `p` becoming `p · scale + offset`. Used to check the bare models
    /// against the TFLite runtime on inputs both sides can build exactly.
    pub fn nearest_tensor(&self, n: usize, scale: f32, offset: f32) -> Vec<f32> {
        let mut out = Vec::with_capacity(n * n * 3);
        for j in 0..n {
            let y = j * self.height / n;
            for i in 0..n {
                let x = i * self.width / n;
                let p = 3 * (y * self.width + x);
                out.extend(
                    self.data[p..p + 3]
                        .iter()
                        .map(|&b| f32::from(b) * scale + offset),
                );
            }
        }
        out
    }
}

/// What a crop reads outside the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Border {
    /// Black (byte 0).
    Zero,
    /// The nearest edge pixel.
    Replicate,
}

/// A rotated rectangle in image pixels: centre, size and rotation (radians, clockwise on
/// screen, i.e. from +u towards +v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelRect {
    pub centre: [f64; 2],
    pub size: [f64; 2],
    pub rotation: f64,
}

impl PixelRect {
    /// The image point of the crop coordinates `(s, t)` in `[0, 1]²` (fractions of the
    /// rectangle from its top-left corner).
    pub fn point(&self, s: f64, t: f64) -> [f64; 2] {
        let (sin, cos) = self.rotation.sin_cos();
        let (x, y) = ((s - 0.5) * self.size[0], (t - 0.5) * self.size[1]);
        [
            self.centre[0] + cos * x - sin * y,
            self.centre[1] + sin * x + cos * y,
        ]
    }

    /// The crop coordinates `(s, t)` of the image point `p` (inverse of [`Self::point`]).
    pub fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let (sin, cos) = self.rotation.sin_cos();
        let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
        [
            (cos * dx + sin * dy) / self.size[0] + 0.5,
            (-sin * dx + cos * dy) / self.size[1] + 0.5,
        ]
    }
}

/// Crops `rect` out of `image` into an `n x n` RGB tensor (NHWC, row-major): bilinear
/// sampling, rounded to bytes as OpenCV does, then `p · scale + offset`.
pub fn crop(
    image: &RgbImage,
    rect: &PixelRect,
    n: usize,
    border: Border,
    scale: f32,
    offset: f32,
) -> Vec<f32> {
    let (w, h) = (image.width as i64, image.height as i64);
    let px = |x: i64, y: i64, c: usize| -> f64 {
        let (x, y) = match border {
            Border::Zero if x < 0 || y < 0 || x >= w || y >= h => return 0.0,
            Border::Zero => (x, y),
            Border::Replicate => (x.clamp(0, w - 1), y.clamp(0, h - 1)),
        };
        f64::from(image.data[3 * (y * w + x) as usize + c])
    };
    let mut out = Vec::with_capacity(n * n * 3);
    let nf = n as f64;
    for j in 0..n {
        for i in 0..n {
            let [sx, sy] = rect.point(i as f64 / nf, j as f64 / nf);
            // OpenCV's bilinear warp samples at 1/32-pixel steps (`INTER_TAB_SIZE`).
            let (sx, sy) = ((sx * 32.0).round() / 32.0, (sy * 32.0).round() / 32.0);
            let (x0, y0) = (sx.floor(), sy.floor());
            let (fx, fy) = (sx - x0, sy - y0);
            let (x0, y0) = (x0 as i64, y0 as i64);
            for c in 0..3 {
                let top = px(x0, y0, c) * (1.0 - fx) + px(x0 + 1, y0, c) * fx;
                let bottom = px(x0, y0 + 1, c) * (1.0 - fx) + px(x0 + 1, y0 + 1, c) * fx;
                let v = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0);
                out.push(v as f32 * scale + offset);
            }
        }
    }
    out
}

/// Reads an 8-bit PNG (RGB, RGBA, grey) as an [`RgbImage`], within `limits`.
pub fn read_png(path: &std::path::Path, limits: &Limits) -> Result<RgbImage, CameraError> {
    let bytes = std::fs::read(path).map_err(|e| CameraError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    decode_png(&bytes, limits)
}

/// Decodes 8-bit PNG bytes (RGB, RGBA, grey) as an [`RgbImage`], within `limits` (checked
/// on the header, before the pixels are allocated).
pub fn decode_png(bytes: &[u8], limits: &Limits) -> Result<RgbImage, CameraError> {
    let png_err = |source| CameraError::Png {
        image: "colour",
        source,
    };
    match png::decode(bytes, limits).map_err(png_err)? {
        PngImage::Rgb8 {
            width,
            height,
            data,
        } => RgbImage::new(width as usize, height as usize, data),
        PngImage::Grey16 { .. } => Err(CameraError::Image(
            "a 16-bit grey PNG is depth, not colour".into(),
        )),
    }
}
