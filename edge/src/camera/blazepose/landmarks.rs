//! The landmark model's post-processing, as MediaPipe's
//! `tensors_to_pose_landmarks_and_segmentation` and `pose_landmark_by_roi` graphs: decoding
//! (`TensorsToLandmarks`, sigmoid visibility and presence), the heatmap refinement
//! (`RefineLandmarksFromHeatmap`, 9 x 9 kernel, see [`HEATMAP_KERNEL`]), the projection from
//! the crop to the image (`LandmarkProjection`), the world landmarks' rotation
//! (`WorldLandmarkProjection`) and the segmentation mask's warp back to the image.

use super::roi::Roi;
use crate::camera::image::PixelRect;

/// Landmark model input size, pixels (square).
pub const INPUT_SIZE: usize = 256;
/// Landmarks the model outputs (33 body landmarks, then 6 auxiliary ones).
pub const MODEL_LANDMARKS: usize = 39;
/// Body landmarks kept (the BlazePose topology, `KeypointName::blazepose`).
pub const BODY_LANDMARKS: usize = 33;
/// Heatmap refinement kernel, cells: 9, what the official Python runtime
/// (`mediapipe==0.10.21`, `mp.solutions.pose`) runs, although its graph
/// (`tensors_to_pose_landmarks_and_segmentation.pbtxt`) asks for 7. The Python solution hands
/// the graph config to the C++ runtime as a Python proto, and `solutions/pose.py` does not
/// import `refine_landmarks_from_heatmap_calculator_pb2`, so the unregistered option
/// extension is dropped and the calculator falls back to its proto defaults (`kernel_size`
/// 9, `min_confidence_to_refine` 0.5). With 7 the landmarks of limbs outside the photo
/// differ from the official runtime by up to 1.2e-2 (normalized); with 9, MediaPipe's own
/// output tensors reproduce it to < 3.1e-6 and SAMe's landmarks are within 5.3e-4.
/// `docs/camera.md` gives the evidence.
pub const HEATMAP_KERNEL: usize = 9;
/// Minimum heatmap confidence to refine a landmark (the option's default, 0.5).
const MIN_REFINE_CONFIDENCE: f32 = 0.5;

/// A landmark in normalized image coordinates: `x` = u / width, `y` = v / height, `z` depth
/// relative to the hips on the scale of `x`; visibility and presence in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub visibility: f32,
    pub presence: f32,
}

/// A segmentation mask: probability of "person" per image pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Mask {
    /// The probability at pixel `(u, v)` (0 outside).
    pub fn at(&self, u: usize, v: usize) -> f32 {
        if u < self.width && v < self.height {
            self.data[v * self.width + u]
        } else {
            0.0
        }
    }
}

pub(super) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// The 39 landmarks in the crop's normalized coordinates, refined by the heatmap
/// (`heatmap`: 64 x 64 x 39, NHWC logits).
pub fn decode(raw: &[f32], heatmap: &[f32], heatmap_size: [usize; 2]) -> Vec<Landmark> {
    let s = INPUT_SIZE as f32;
    let mut out: Vec<Landmark> = raw
        .chunks_exact(5)
        .take(MODEL_LANDMARKS)
        .map(|r| Landmark {
            x: r[0] / s,
            y: r[1] / s,
            z: r[2] / s,
            visibility: sigmoid(r[3]),
            presence: sigmoid(r[4]),
        })
        .collect();
    let [hh, hw] = heatmap_size;
    let channels = MODEL_LANDMARKS;
    if heatmap.len() != hh * hw * channels {
        return out;
    }
    let offset = (HEATMAP_KERNEL - 1) / 2;
    for (k, lm) in out.iter_mut().enumerate() {
        // MediaPipe truncates towards zero (and checks the column against the height).
        let (col, row) = ((lm.x * hw as f32) as i64, (lm.y * hh as f32) as i64);
        if col < 0 || col >= hw as i64 || row < 0 || col >= hh as i64 {
            continue;
        }
        let (col, row) = (col as usize, row as usize);
        let (c0, c1) = (col.saturating_sub(offset), (col + offset + 1).min(hw));
        let (r0, r1) = (row.saturating_sub(offset), (row + offset + 1).min(hh));
        let (mut sum, mut wc, mut wr, mut max) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for r in r0..r1 {
            for c in c0..c1 {
                let conf = sigmoid(heatmap[(r * hw + c) * channels + k]);
                sum += conf;
                max = max.max(conf);
                wc += c as f32 * conf;
                wr += r as f32 * conf;
            }
        }
        if max >= MIN_REFINE_CONFIDENCE && sum > 0.0 {
            lm.x = wc / hw as f32 / sum;
            lm.y = wr / hh as f32 / sum;
        }
    }
    out
}

/// Projects crop landmarks into the image's normalized coordinates through `roi`.
pub fn project(landmarks: &[Landmark], roi: &Roi) -> Vec<Landmark> {
    let (sin, cos) = (roi.rotation as f32).sin_cos();
    landmarks
        .iter()
        .map(|l| {
            let (x, y) = (l.x - 0.5, l.y - 0.5);
            Landmark {
                x: (cos * x - sin * y) * roi.width as f32 + roi.x_center as f32,
                y: (sin * x + cos * y) * roi.height as f32 + roi.y_center as f32,
                z: l.z * roi.width as f32,
                ..*l
            }
        })
        .collect()
}

/// World landmarks (metres, origin between the hips, the model's axes turned by the ROI's
/// rotation), from the raw 39 x 3 output.
pub fn world(raw: &[f32], roi: &Roi) -> Vec<[f32; 3]> {
    let (sin, cos) = (roi.rotation as f32).sin_cos();
    raw.chunks_exact(3)
        .take(MODEL_LANDMARKS)
        .map(|p| [cos * p[0] - sin * p[1], sin * p[0] + cos * p[1], p[2]])
        .collect()
}

/// The crop's segmentation logits (`INPUT_SIZE²`) as person probabilities over the whole
/// `width x height` image: each pixel reads the crop bilinearly at its crop coordinates,
/// zero outside the crop.
pub fn mask(logits: &[f32], rect: &PixelRect, width: usize, height: usize) -> Mask {
    let n = INPUT_SIZE;
    let prob: Vec<f32> = logits.iter().map(|&l| sigmoid(l)).collect();
    let at = |i: i64, j: i64| -> f32 {
        if i < 0 || j < 0 || i >= n as i64 || j >= n as i64 || prob.len() != n * n {
            0.0
        } else {
            prob[j as usize * n + i as usize]
        }
    };
    let mut data = Vec::with_capacity(width * height);
    for v in 0..height {
        for u in 0..width {
            let [s, t] = rect.local([u as f64, v as f64]);
            let (x, y) = (s * n as f64, t * n as f64);
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
            let (x0, y0) = (x0 as i64, y0 as i64);
            let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
            let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
            data.push(top * (1.0 - fy) + bottom * fy);
        }
    }
    Mask {
        width,
        height,
        data,
    }
}
