//! Keypoints the way an RGB-D camera front end sees them.
//!
//! For every BlazePose landmark with a model counterpart ([`Landmarks`]), the 2D keypoint is
//! the projection of the true point (a posed joint head, a midpoint, or a vertex of the
//! perturbed skin) plus the detector's pixel noise. Its 3D position is the back-projection of
//! that pixel with the median measured depth of the body pixels in a 7 x 7 window: a point
//! on the visible skin surface, in front of the joint, never the joint itself. Then the 3D
//! noise of [`SceneOptions::keypoint_sigma_m`] is added.
//!
//! | what is at the pixel | depth status | confidence |
//! |---|---|---|
//! | body with measured depth | `measured` | 0.9 |
//! | the occluder | `inconsistent` (position at the occluder's depth) | 0.1 |
//! | body without depth in the window | `missing` (position at the median body depth) | 0.2 |
//! | outside the image | not reported | |

use nalgebra::{Point3, Vector3};
use rand_chacha::ChaCha8Rng;
use same_schemas::stats::median;
use same_schemas::{DepthStatus, Keypoint2d, Keypoint3d, KeypointName};

use super::noise::gaussian;
use super::raycast::PixelLabel;
use super::{PinholeCamera, SceneOptions};
use crate::body::fit::{Landmarks, ModelPoint};

/// Half side of the depth window, pixels.
const WINDOW: i64 = 3;

/// The rendered image data the keypoints are read from.
pub(super) struct Images<'a> {
    pub camera: &'a PinholeCamera,
    pub labels: &'a [PixelLabel],
    /// Measured depth (after noise and holes), metres.
    pub depth: &'a [Option<f64>],
}

/// The 2D and 3D keypoints (see the module documentation).
pub(super) fn observe(
    rng: &mut ChaCha8Rng,
    landmarks: &Landmarks,
    heads: &[Point3<f64>],
    skin: &[Point3<f64>],
    images: &Images<'_>,
    options: &SceneOptions,
) -> (Vec<Keypoint2d>, Vec<Keypoint3d>) {
    let camera = images.camera;
    let (w, h) = (camera.width() as i64, camera.height() as i64);
    let body_depth: Vec<f64> = images
        .labels
        .iter()
        .zip(images.depth)
        .filter(|(l, _)| **l == PixelLabel::Body)
        .filter_map(|(_, z)| *z)
        .collect();
    let fallback_depth = median(body_depth);
    let mut k2 = Vec::new();
    let mut k3 = Vec::new();
    for (name, point) in landmarks.iter() {
        if !KeypointName::blazepose().contains(&name) {
            continue;
        }
        let truth = match point {
            ModelPoint::Joint(j) => heads[j],
            ModelPoint::Midpoint(a, b) => nalgebra::center(&heads[a], &heads[b]),
            ModelPoint::Vertex(v) => skin[v as usize],
        };
        let pixel_noise = (
            gaussian(rng) * options.keypoint_pixel_sigma,
            gaussian(rng) * options.keypoint_pixel_sigma,
        );
        let jitter =
            Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * options.keypoint_sigma_m;
        let Some(mut uv) = camera.project(&truth) else {
            continue;
        };
        uv.x += pixel_noise.0;
        uv.y += pixel_noise.1;
        let Some((u, v)) = camera.pixel(&uv) else {
            continue;
        };
        let at = v * camera.width() + u;
        let mut window = Vec::new();
        for dv in -WINDOW..=WINDOW {
            for du in -WINDOW..=WINDOW {
                let (uu, vv) = (u as i64 + du, v as i64 + dv);
                if uu < 0 || vv < 0 || uu >= w || vv >= h {
                    continue;
                }
                let i = (vv * w + uu) as usize;
                if images.labels[i] == PixelLabel::Body
                    && let Some(z) = images.depth[i]
                {
                    window.push(z);
                }
            }
        }
        let (status, confidence, depth) = if images.labels[at] == PixelLabel::Occluder {
            (DepthStatus::Inconsistent, 0.1, images.depth[at])
        } else if let Some(z) = median(window) {
            (DepthStatus::Measured, 0.9, Some(z))
        } else {
            (DepthStatus::Missing, 0.2, fallback_depth)
        };
        let Some(z) = depth.or(fallback_depth) else {
            continue;
        };
        k2.push(Keypoint2d {
            name,
            uv: [uv.x, uv.y],
            confidence,
        });
        let p = camera.back_project(uv.x, uv.y, z) + jitter;
        k3.push(Keypoint3d {
            name,
            position: p.coords.into(),
            confidence,
            depth: status,
        });
    }
    (k2, k3)
}
