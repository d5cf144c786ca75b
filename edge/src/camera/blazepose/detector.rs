//! The pose detector's post-processing, as MediaPipe's `pose_detection_cpu` graph: SSD
//! anchors (`SsdAnchorsCalculator`), box and keypoint decoding (`TensorsToDetections`),
//! weighted non-maximum suppression and the letterbox removal.

/// Detector input size, pixels (square).
pub const INPUT_SIZE: usize = 224;
/// Anchors of the detector (2 · 28² + 2 · 14² + 6 · 7²).
pub const NUM_ANCHORS: usize = 2254;
/// Values per anchor: box (x, y, w, h) then 4 keypoints (x, y).
pub const NUM_COORDS: usize = 12;
/// Minimum score of a detection (`min_detection_confidence`).
pub const MIN_SCORE: f32 = 0.5;
/// IoU above which detections are merged.
const MIN_SUPPRESSION_IOU: f32 = 0.3;
/// Raw scores are clipped to ±this before the sigmoid.
const SCORE_CLIP: f32 = 100.0;
/// Strides of the anchor layers (`num_layers: 5`).
const STRIDES: [usize; 5] = [8, 16, 32, 32, 32];

/// A person detection, normalized image coordinates (`x` = u / width, `y` = v / height).
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Sigmoid score in `[0, 1]`.
    pub score: f32,
    /// `[xmin, ymin, width, height]`.
    pub bbox: [f32; 4],
    /// Keypoints: hip centre, a point on the body's circumscribing circle, shoulder centre,
    /// a point on the upper body's circle.
    pub keypoints: [[f32; 2]; 4],
}

/// Anchor centres, normalized, in the detector's output order.
pub fn anchors() -> Vec<[f32; 2]> {
    let mut out = Vec::with_capacity(NUM_ANCHORS);
    let mut layer = 0;
    while layer < STRIDES.len() {
        let mut last = layer;
        let mut per_cell = 0;
        while last < STRIDES.len() && STRIDES[last] == STRIDES[layer] {
            // One aspect ratio (1.0) and the interpolated scale: two anchors per layer.
            per_cell += 2;
            last += 1;
        }
        let size = INPUT_SIZE.div_ceil(STRIDES[layer]);
        for y in 0..size {
            for x in 0..size {
                let c = [
                    (x as f32 + 0.5) / size as f32,
                    (y as f32 + 0.5) / size as f32,
                ];
                out.extend(std::iter::repeat_n(c, per_cell));
            }
        }
        layer = last;
    }
    out
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// The candidate detections (score ≥ [`MIN_SCORE`]) of the raw outputs, in the detector
/// input's normalized coordinates.
pub fn decode(regressors: &[f32], logits: &[f32], anchors: &[[f32; 2]]) -> Vec<Detection> {
    let scale = INPUT_SIZE as f32;
    anchors
        .iter()
        .zip(logits)
        .zip(regressors.chunks_exact(NUM_COORDS))
        .filter_map(|((a, &logit), r)| {
            let score = sigmoid(logit.clamp(-SCORE_CLIP, SCORE_CLIP));
            if score < MIN_SCORE {
                return None;
            }
            let (xc, yc) = (r[0] / scale + a[0], r[1] / scale + a[1]);
            let (w, h) = (r[2] / scale, r[3] / scale);
            let mut keypoints = [[0.0; 2]; 4];
            for (k, kp) in keypoints.iter_mut().enumerate() {
                *kp = [r[4 + 2 * k] / scale + a[0], r[5 + 2 * k] / scale + a[1]];
            }
            Some(Detection {
                score,
                bbox: [xc - w / 2.0, yc - h / 2.0, w, h],
                keypoints,
            })
        })
        .collect()
}

fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let ix = (a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0]);
    let iy = (a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1]);
    if ix <= 0.0 || iy <= 0.0 {
        return 0.0;
    }
    let inter = ix * iy;
    let union = a[2] * a[3] + b[2] * b[3] - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// MediaPipe's weighted NMS, first output only: the best candidate, with its box and
/// keypoints replaced by the score-weighted mean over the candidates overlapping it by
/// more than 0.3 IoU (itself included).
pub fn best(candidates: &[Detection]) -> Option<Detection> {
    let top = candidates
        .iter()
        .enumerate()
        .max_by(|(i, a), (j, b)| a.score.total_cmp(&b.score).then(j.cmp(i)))?
        .1;
    let mut total = 0.0f32;
    let mut corners = [0.0f32; 4];
    let mut keypoints = [[0.0f32; 2]; 4];
    for c in candidates
        .iter()
        .filter(|c| iou(&c.bbox, &top.bbox) > MIN_SUPPRESSION_IOU)
    {
        total += c.score;
        corners[0] += c.bbox[0] * c.score;
        corners[1] += c.bbox[1] * c.score;
        corners[2] += (c.bbox[0] + c.bbox[2]) * c.score;
        corners[3] += (c.bbox[1] + c.bbox[3]) * c.score;
        for (k, kp) in keypoints.iter_mut().enumerate() {
            kp[0] += c.keypoints[k][0] * c.score;
            kp[1] += c.keypoints[k][1] * c.score;
        }
    }
    if total <= 0.0 {
        return Some(top.clone());
    }
    let c = corners.map(|v| v / total);
    Some(Detection {
        score: top.score,
        bbox: [c[0], c[1], c[2] - c[0], c[3] - c[1]],
        keypoints: keypoints.map(|[x, y]| [x / total, y / total]),
    })
}

/// Maps a detection from the letterboxed square input to the image's normalized
/// coordinates; `padding` is `[x, y]`, the fraction of the input padded on each side.
pub fn remove_letterbox(d: &Detection, padding: [f32; 2]) -> Detection {
    let [px, py] = padding;
    let (sx, sy) = (1.0 - 2.0 * px, 1.0 - 2.0 * py);
    Detection {
        score: d.score,
        bbox: [
            (d.bbox[0] - px) / sx,
            (d.bbox[1] - py) / sy,
            d.bbox[2] / sx,
            d.bbox[3] / sy,
        ],
        keypoints: d.keypoints.map(|[x, y]| [(x - px) / sx, (y - py) / sy]),
    }
}
