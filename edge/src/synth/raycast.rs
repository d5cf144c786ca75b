//! Depth by ray casting: one ray per pixel against the posed skin (a parry3d triangle mesh
//! whose BVH is built once per frame), the bed slab and the occluder.

use nalgebra::{Point3, Vector3};
use parry3d::math::{Pose as ParryPose, Rot3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cuboid, TriMesh as ParryTriMesh};

use super::{PinholeCamera, SynthError};
use crate::convert;

/// What a pixel's ray hits first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelLabel {
    /// Nothing within range.
    Nothing,
    /// The bed.
    Bed,
    /// The subject's skin.
    Body,
    /// The occluder over an arm.
    Occluder,
}

impl PixelLabel {
    /// The value of the label in the 8-bit mask image (0, 1, 2, 3).
    pub fn code(self) -> u8 {
        match self {
            PixelLabel::Nothing => 0,
            PixelLabel::Bed => 1,
            PixelLabel::Body => 2,
            PixelLabel::Occluder => 3,
        }
    }
}

/// An axis-aligned box in `camera`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slab {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl Slab {
    fn shape(&self) -> (Cuboid, ParryPose) {
        let half = (self.max - self.min) / 2.0;
        let centre = nalgebra::center(&self.min, &self.max);
        (
            Cuboid::new(convert::to_parry(&half)),
            ParryPose::from_parts(convert::point_to_parry(&centre), Rot3::IDENTITY),
        )
    }
}

/// One pixel's first hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub label: PixelLabel,
    /// Depth (`z` in `camera`), metres; 0 for [`PixelLabel::Nothing`].
    pub depth_m: f64,
    /// Unit surface normal at the hit, `camera`, facing the camera.
    pub normal: Vector3<f64>,
}

/// The scene's geometry, ready for ray casting.
pub struct Scene {
    skin: ParryTriMesh,
    bed: (Cuboid, ParryPose),
    occluder: Option<(Cuboid, ParryPose)>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("skin_triangles", &self.skin.indices().len())
            .field("occluder", &self.occluder.is_some())
            .finish()
    }
}

/// Rays end this far from the camera, metres.
const MAX_RANGE_M: f32 = 10.0;

impl Scene {
    /// The scene of the posed skin `skin` (`camera`), the bed and the occluder.
    pub fn new(
        skin: &[Point3<f64>],
        triangles: &[[u32; 3]],
        bed: Slab,
        occluder: Option<Slab>,
    ) -> Result<Self, SynthError> {
        let skin = ParryTriMesh::new(
            skin.iter().map(convert::point_to_parry).collect(),
            triangles.to_vec(),
        )
        .map_err(|e| SynthError::Scene(format!("posed skin: {e}")))?;
        Ok(Scene {
            skin,
            bed: bed.shape(),
            occluder: occluder.map(|o| o.shape()),
        })
    }

    /// The first hit along the ray from the camera centre in direction `dir` (z = 1).
    pub fn cast(&self, dir: &Vector3<f64>) -> Hit {
        let ray = Ray::new(convert::to_parry(&Vector3::zeros()), convert::to_parry(dir));
        let mut best: Option<(PixelLabel, f32, parry3d::math::Vector)> = None;
        let mut consider = |label, hit: Option<parry3d::query::RayIntersection>| {
            if let Some(h) = hit
                && best.is_none_or(|(_, t, _)| h.time_of_impact < t)
            {
                best = Some((label, h.time_of_impact, h.normal));
            }
        };
        consider(
            PixelLabel::Body,
            self.skin
                .cast_local_ray_and_get_normal(&ray, MAX_RANGE_M, false),
        );
        consider(
            PixelLabel::Bed,
            self.bed
                .0
                .cast_ray_and_get_normal(&self.bed.1, &ray, MAX_RANGE_M, true),
        );
        if let Some((shape, pose)) = &self.occluder {
            consider(
                PixelLabel::Occluder,
                shape.cast_ray_and_get_normal(pose, &ray, MAX_RANGE_M, true),
            );
        }
        match best {
            None => Hit {
                label: PixelLabel::Nothing,
                depth_m: 0.0,
                normal: -Vector3::z(),
            },
            Some((label, t, n)) => {
                let mut normal = convert::from_parry(n)
                    .try_normalize(f64::MIN_POSITIVE)
                    .unwrap_or(-Vector3::z());
                if normal.dot(dir) > 0.0 {
                    normal = -normal;
                }
                Hit {
                    label,
                    // The direction has z = 1, so the ray parameter is the depth.
                    depth_m: f64::from(t) * dir.z,
                    normal,
                }
            }
        }
    }

    /// Casts every pixel of `camera`, row-major.
    pub fn render(&self, camera: &PinholeCamera) -> Vec<Hit> {
        let (w, h) = (camera.width(), camera.height());
        let mut hits = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                hits.push(self.cast(&camera.ray(u as f64, v as f64)));
            }
        }
        hits
    }
}
