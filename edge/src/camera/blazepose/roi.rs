//! The landmark model's region of interest from a detection, as MediaPipe's
//! `pose_detection_to_roi` graph: the hip centre (keypoint 0) is the centre, twice the
//! distance to keypoint 1 the side, the hip→shoulder direction is turned upright
//! (`AlignmentPointsRectsCalculator`, target 90°), then the square is scaled by 1.25
//! (`RectTransformationCalculator`, `square_long`).

use super::detector::Detection;
use crate::camera::image::PixelRect;

/// Scale from the detection's circle to the landmark crop.
const ROI_SCALE: f64 = 1.25;

/// A rotated rectangle in normalized image coordinates (MediaPipe `NormalizedRect`):
/// centre and size as fractions of the image width and height, rotation in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roi {
    pub x_center: f64,
    pub y_center: f64,
    pub width: f64,
    pub height: f64,
    pub rotation: f64,
}

impl Roi {
    /// The rectangle in pixels of a `width x height` image.
    pub fn pixels(&self, width: usize, height: usize) -> PixelRect {
        let (w, h) = (width as f64, height as f64);
        PixelRect {
            centre: [self.x_center * w, self.y_center * h],
            size: [self.width * w, self.height * h],
            rotation: self.rotation,
        }
    }
}

/// `angle` wrapped into `[-π, π)`.
fn normalize_radians(angle: f64) -> f64 {
    use std::f64::consts::PI;
    angle - 2.0 * PI * ((angle + PI) / (2.0 * PI)).floor()
}

/// The ROI of `d` (normalized image coordinates) in a `width x height` image.
pub fn roi_from_detection(d: &Detection, width: usize, height: usize) -> Roi {
    let (w, h) = (width as f64, height as f64);
    let [x0, y0] = [
        f64::from(d.keypoints[0][0]) * w,
        f64::from(d.keypoints[0][1]) * h,
    ];
    let [x1, y1] = [
        f64::from(d.keypoints[1][0]) * w,
        f64::from(d.keypoints[1][1]) * h,
    ];
    let side = 2.0 * (x1 - x0).hypot(y1 - y0);
    let rotation = normalize_radians(std::f64::consts::FRAC_PI_2 - (-(y1 - y0)).atan2(x1 - x0));
    let long = side * ROI_SCALE;
    Roi {
        x_center: x0 / w,
        y_center: y0 / h,
        width: long / w,
        height: long / h,
        rotation,
    }
}
