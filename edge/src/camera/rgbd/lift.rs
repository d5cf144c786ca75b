//! 2D landmarks to 3D with depth: the median of the valid depths in a window around the
//! landmark, checked against the depth BlazePose's world landmarks predict; a landmark with
//! too few depths is [`DepthStatus::Missing`], one whose depth disagrees (an occluder, an
//! edge, the bed) is [`DepthStatus::Inconsistent`], and both get the predicted depth.

use same_schemas::{DepthStatus, Keypoint2d, Keypoint3d, KeypointName};

use super::depth::DepthImage;
use crate::camera::CameraError;
use crate::camera::blazepose::Pose;
use crate::synth::PinholeCamera;

/// How landmarks are lifted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftOptions {
    /// Half side of the depth window, pixels.
    pub radius_px: usize,
    /// Fewest valid depths in the window for a measurement.
    pub min_samples: usize,
    /// Largest disagreement between measured and predicted depth, metres.
    pub max_disagreement_m: f32,
    /// Confidence factor of a landmark whose depth is estimated.
    pub estimated_confidence: f64,
}

impl Default for LiftOptions {
    fn default() -> Self {
        LiftOptions {
            radius_px: 3,
            min_samples: 5,
            max_disagreement_m: 0.12,
            estimated_confidence: 0.5,
        }
    }
}

/// The median of depths, metres (see [`same_schemas::stats::median`]).
fn median(v: &[f32]) -> Option<f32> {
    same_schemas::stats::median(v.iter().map(|&x| f64::from(x))).map(|m| m as f32)
}

/// The 2D keypoints (pixels, confidence = visibility) and the lifted 3D keypoints
/// (`camera`, metres) of `pose`.
pub fn lift(
    pose: &Pose,
    depth: &DepthImage,
    camera: &PinholeCamera,
    o: &LiftOptions,
) -> Result<(Vec<Keypoint2d>, Vec<Keypoint3d>), CameraError> {
    let (w, h) = (depth.width(), depth.height());
    let names = KeypointName::blazepose();
    let uv: Vec<[f64; 2]> = pose
        .landmarks
        .iter()
        .map(|l| [f64::from(l.x) * w as f64, f64::from(l.y) * h as f64])
        .collect();
    // The measured depth of each landmark, if its window has enough depth.
    let r = o.radius_px as i64;
    let measured: Vec<Option<f32>> = uv
        .iter()
        .map(|[u, v]| {
            let (cu, cv) = (u.round() as i64, v.round() as i64);
            let mut z = Vec::new();
            for dv in -r..=r {
                for du in -r..=r {
                    let (x, y) = (cu + du, cv + dv);
                    if x >= 0 && y >= 0 {
                        if let Some(d) = depth.at(x as usize, y as usize) {
                            z.push(d);
                        }
                    }
                }
            }
            if z.len() >= o.min_samples {
                median(&z)
            } else {
                None
            }
        })
        .collect();
    // Depth of the hip centre: the median over measured landmarks of depth minus the world
    // landmark's depth offset, else the median depth of the person.
    let offsets: Vec<f32> = measured
        .iter()
        .zip(&pose.world)
        .filter_map(|(m, wl)| m.map(|z| z - wl[2]))
        .collect();
    let hips = match median(&offsets) {
        Some(z) => z,
        None => {
            let person: Vec<f32> = (0..w * h)
                .filter(|i| pose.mask.at(i % w, i / w) > 0.5)
                .filter_map(|i| depth.values()[i])
                .collect();
            median(&person).ok_or_else(|| {
                CameraError::Depth("no depth on the person: landmarks cannot be lifted".into())
            })?
        }
    };
    let mut k2 = Vec::with_capacity(names.len());
    let mut k3 = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        let l = &pose.landmarks[i];
        let confidence = f64::from(l.visibility.min(l.presence)).clamp(0.0, 1.0);
        k2.push(Keypoint2d {
            name: *name,
            uv: uv[i],
            confidence,
        });
        let predicted = hips + pose.world[i][2];
        let (z, status) = match measured[i] {
            None => (predicted, DepthStatus::Missing),
            Some(z) if (z - predicted).abs() > o.max_disagreement_m => {
                (predicted, DepthStatus::Inconsistent)
            }
            Some(z) => (z, DepthStatus::Measured),
        };
        let confidence = match status {
            DepthStatus::Measured => confidence,
            _ => confidence * o.estimated_confidence,
        };
        let p = camera.back_project(uv[i][0], uv[i][1], f64::from(z));
        k3.push(Keypoint3d {
            name: *name,
            position: [p.x, p.y, p.z],
            confidence,
            depth: status,
        });
    }
    Ok((k2, k3))
}
