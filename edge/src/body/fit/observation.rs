//! Fitting a [`BodyObservation`]: its keypoints and its skin (a mesh, or an organized cloud
//! triangulated here) handed to [`fit`](super::fit).
//!
//! An observation in `camera` (a camera frame or a synthetic one) is seen from the camera
//! centre, the origin: [`FitOptions::camera_centre`] is set to it, so that measured keypoint
//! depths are read as skin points and only camera-facing model vertices are pulled to the
//! partial skin. An observation in `world` (a CT skin, a mesh file) is a whole body.
//!
//! An organized cloud becomes a mesh by joining each 2 x 2 block of neighbouring points into
//! two triangles, wound counter-clockwise seen from the camera (outward), unless the block
//! spans more than [`MAX_DEPTH_JUMP`] of its nearest depth (a silhouette or occlusion edge).

use nalgebra::Point3;
use same_schemas::{BodyObservation, Frame, Keypoint3d, SkinSurface, Validate};

use super::{FitError, FitOptions, FittedBody, fit};
use crate::body::BodyModel;
use crate::mesh_io::TriMesh;

/// Largest depth spread within a triangulated 2 x 2 block, as a share of its nearest depth.
pub const MAX_DEPTH_JUMP: f64 = 0.03;

/// What the fit takes from an observation.
#[derive(Debug, Clone)]
pub struct ObservedInputs {
    pub keypoints: Vec<Keypoint3d>,
    pub skin: Option<TriMesh>,
    /// The camera centre, for an observation in `camera`.
    pub camera_centre: Option<Point3<f64>>,
}

impl ObservedInputs {
    /// Checks `observation` (the schema's rules) and converts its skin.
    pub fn new(observation: &BodyObservation) -> Result<Self, FitError> {
        observation
            .validate()
            .map_err(|e| FitError::Observation(e.to_string()))?;
        let skin = match &observation.skin {
            None => None,
            Some(SkinSurface::Mesh { mesh }) => {
                Some(TriMesh::from_schema("observation skin", mesh)?)
            }
            Some(SkinSurface::OrganizedCloud {
                width,
                height,
                points,
            }) => Some(triangulate_cloud(
                *width as usize,
                *height as usize,
                points,
            )?),
        };
        Ok(ObservedInputs {
            keypoints: observation.keypoints_3d.clone(),
            skin,
            camera_centre: (observation.frame == Frame::Camera).then(Point3::origin),
        })
    }
}

/// Fits `observation` with `options` (its `camera_centre` replaced as the module says).
pub fn fit_observation<'m>(
    model: &'m BodyModel,
    observation: &BodyObservation,
    options: &FitOptions,
) -> Result<FittedBody<'m>, FitError> {
    let inputs = ObservedInputs::new(observation)?;
    let options = FitOptions {
        camera_centre: inputs.camera_centre,
        ..options.clone()
    };
    fit(model, &inputs.keypoints, inputs.skin.as_ref(), &options)
}

/// The mesh of an organized cloud (see the module documentation); its frame is the cloud's.
pub fn triangulate_cloud(
    width: usize,
    height: usize,
    points: &[Option<[f32; 3]>],
) -> Result<TriMesh, FitError> {
    if points.len() != width * height {
        return Err(FitError::Observation(format!(
            "organized cloud of {width} x {height} has {} points",
            points.len()
        )));
    }
    let mut index = vec![u32::MAX; points.len()];
    let mut vertices = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if let Some(p) = p {
            index[i] = vertices.len() as u32;
            vertices.push(Point3::from(p.map(f64::from)));
        }
    }
    let mut triangles = Vec::new();
    let ok = |ids: &[u32]| {
        if ids.contains(&u32::MAX) {
            return false;
        }
        let z: Vec<f64> = ids.iter().map(|&i| vertices[i as usize].z).collect();
        let lo = z.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        lo > 0.0 && hi - lo <= MAX_DEPTH_JUMP * lo
    };
    for v in 0..height.saturating_sub(1) {
        for u in 0..width.saturating_sub(1) {
            let p00 = index[v * width + u];
            let p10 = index[v * width + u + 1];
            let p01 = index[(v + 1) * width + u];
            let p11 = index[(v + 1) * width + u + 1];
            // (p00, p01, p10) winds counter-clockwise seen from the camera (-z).
            if ok(&[p00, p01, p10]) {
                triangles.push([p00, p01, p10]);
            }
            if ok(&[p10, p01, p11]) {
                triangles.push([p10, p01, p11]);
            }
        }
    }
    if triangles.is_empty() {
        return Err(FitError::SkinTooSmall {
            vertices: vertices.len(),
            needed: 3,
        });
    }
    Ok(TriMesh::new(
        "observation skin cloud",
        &vertices,
        &triangles,
    )?)
}
