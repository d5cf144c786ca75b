//! Depth images: registered to the colour image, `z` in metres per pixel, `None` where the
//! sensor gave no depth.

use crate::camera::CameraError;

/// Nearest depth the front end accepts, metres (closer is sensor noise).
pub const MIN_DEPTH_M: f32 = 0.1;
/// Farthest depth the front end accepts, metres.
pub const MAX_DEPTH_M: f32 = 10.0;

/// A depth image: `z` (not ray length) in metres, row-major, `None` = missing.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: usize,
    height: usize,
    z: Vec<Option<f32>>,
}

impl DepthImage {
    fn build(width: usize, height: usize, z: Vec<Option<f32>>) -> Result<Self, CameraError> {
        if width == 0 || height == 0 || z.is_empty() {
            return Err(CameraError::Depth("the depth image is empty".into()));
        }
        if z.len() != width * height {
            return Err(CameraError::Depth(format!(
                "{} depth values for {width}x{height} pixels",
                z.len()
            )));
        }
        if z.iter().all(Option::is_none) {
            return Err(CameraError::Depth(format!(
                "no pixel has a depth in [{MIN_DEPTH_M}, {MAX_DEPTH_M}] m (all zero or missing)"
            )));
        }
        Ok(DepthImage { width, height, z })
    }

    /// From millimetres (0 = missing, as ROS `16UC1`).
    pub fn from_millimetres(width: usize, height: usize, mm: &[u16]) -> Result<Self, CameraError> {
        Self::build(
            width,
            height,
            mm.iter().map(|&d| valid(f32::from(d) / 1000.0)).collect(),
        )
    }

    /// From metres (NaN or 0 = missing, as ROS `32FC1`).
    pub fn from_metres(width: usize, height: usize, m: &[f32]) -> Result<Self, CameraError> {
        Self::build(width, height, m.iter().map(|&z| valid(z)).collect())
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// Depth at pixel `(u, v)`, metres.
    pub fn at(&self, u: usize, v: usize) -> Option<f32> {
        (u < self.width && v < self.height)
            .then(|| self.z[v * self.width + u])
            .flatten()
    }

    /// All depths, row-major.
    pub fn values(&self) -> &[Option<f32>] {
        &self.z
    }
}

fn valid(z: f32) -> Option<f32> {
    (z.is_finite() && (MIN_DEPTH_M..=MAX_DEPTH_M).contains(&z)).then_some(z)
}
