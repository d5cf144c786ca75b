//! The pinhole camera of a synthetic frame.
//!
//! Frame `camera` (+x right, +y down, +z forward). Pixel `(u, v)` has its centre at the
//! image coordinates `(u, v)` (the OpenCV and ROS `CameraInfo` convention): a point `p` in
//! `camera` projects to `u = fx · x / z + cx`, `v = fy · y / z + cy`. Depth is `z`, not the
//! length of the ray.

use nalgebra::{Point2, Point3, Vector3};
use same_schemas::{Intrinsics, Validate};

use super::SynthError;

/// A pinhole camera at the origin of `camera`, looking along +z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    intrinsics: Intrinsics,
}

impl Default for PinholeCamera {
    /// 320 x 480 pixels (portrait), square pixels, principal point at the centre, 70°
    /// vertical field of view (`fy = 240 / tan 35°`).
    fn default() -> Self {
        let f = 240.0 / 35f64.to_radians().tan();
        PinholeCamera {
            intrinsics: Intrinsics {
                width: 320,
                height: 480,
                fx: f,
                fy: f,
                cx: 160.0,
                cy: 240.0,
            },
        }
    }
}

impl PinholeCamera {
    /// A camera of the given intrinsics (checked with the schema's rules).
    pub fn new(intrinsics: Intrinsics) -> Result<Self, SynthError> {
        intrinsics
            .validate()
            .map_err(|e| SynthError::Camera(format!("intrinsics: {e}")))?;
        Ok(PinholeCamera { intrinsics })
    }

    /// A camera of `width x height` pixels, square pixels, principal point at the image
    /// centre and a vertical field of view of `vertical_fov_rad` radians.
    pub fn with_fov(width: u32, height: u32, vertical_fov_rad: f64) -> Result<Self, SynthError> {
        if !(vertical_fov_rad.is_finite() && vertical_fov_rad > 0.01 && vertical_fov_rad < 3.0) {
            return Err(SynthError::Camera(format!(
                "vertical field of view {vertical_fov_rad} rad must lie in (0.01, 3)"
            )));
        }
        let f = f64::from(height) / 2.0 / (vertical_fov_rad / 2.0).tan();
        Self::new(Intrinsics {
            width,
            height,
            fx: f,
            fy: f,
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
        })
    }

    /// The intrinsics, pixels.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.intrinsics.width as usize
    }

    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.intrinsics.height as usize
    }

    /// Direction of the ray through pixel centre `(u, v)`, scaled so that its z is 1
    /// (a point at depth `z` along it is `z` times this vector).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let k = &self.intrinsics;
        Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0)
    }

    /// The point of pixel `(u, v)` at depth `z` metres, `camera`.
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::from(self.ray(u, v) * z)
    }

    /// Image coordinates of `p` (`camera`), or `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z <= 1e-6 {
            return None;
        }
        let k = &self.intrinsics;
        Some(Point2::new(
            k.fx * p.x / p.z + k.cx,
            k.fy * p.y / p.z + k.cy,
        ))
    }

    /// The pixel `(column, row)` whose centre is nearest to `uv`, if inside the image.
    pub fn pixel(&self, uv: &Point2<f64>) -> Option<(usize, usize)> {
        let (u, v) = (uv.x.round(), uv.y.round());
        (u >= 0.0 && v >= 0.0 && u < self.width() as f64 && v < self.height() as f64)
            .then_some((u as usize, v as usize))
    }
}
