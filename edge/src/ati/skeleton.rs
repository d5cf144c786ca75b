//! [`SkeletonIndex`]: the predicted skeletal surface `M_skel` (all bone meshes in one BVH,
//! built once per observation) and the clearance `d_skel` of a probe entry segment.

use nalgebra::Point3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::query;
use parry3d::shape::{Segment, TriMesh};
use same_schemas::geometry::expect_frame;
use same_schemas::{BoneState, Frame, Validate};

use super::error::AtiError;
use crate::convert::point_to_parry;

/// The union of the bone surfaces of one observation in `world`, with its BVH.
///
/// Bones are surfaces here: `d_skel` is the distance to the nearest bone triangle, so open
/// bone meshes are fine.
#[derive(Debug, Clone)]
pub struct SkeletonIndex {
    mesh: TriMesh,
    bones: usize,
}

impl SkeletonIndex {
    /// Merges the meshes of `bones` (frame `world`) into one BVH; `None` when no bone has a
    /// triangle (then `s_skel = 1` and `no_skeleton` is flagged).
    pub fn new(bones: &[BoneState]) -> Result<Option<Self>, AtiError> {
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        let mut count = 0;
        for bone in bones {
            let schema = |error| AtiError::BoneSchema {
                bone: bone.bone.clone(),
                error,
            };
            bone.mesh.validate().map_err(schema)?;
            expect_frame(bone.mesh.frame, Frame::World).map_err(|e| schema(e.in_field("frame")))?;
            if bone.mesh.triangles.is_empty() {
                continue;
            }
            let offset = u32::try_from(vertices.len()).map_err(|_| {
                schema(same_schemas::ValidationError::new(
                    same_schemas::Violation::TooMany {
                        len: vertices.len(),
                        max: u32::MAX as usize,
                    },
                ))
            })?;
            vertices.extend(bone.mesh.vertices.iter().map(|v| {
                point_to_parry(&Point3::new(
                    f64::from(v[0]),
                    f64::from(v[1]),
                    f64::from(v[2]),
                ))
            }));
            triangles.extend(bone.mesh.triangles.iter().map(|t| t.map(|k| k + offset)));
            count += 1;
        }
        // `TriMesh::new` fails only without triangles: then there is no skeleton.
        Ok(TriMesh::new(vertices, triangles)
            .ok()
            .map(|mesh| SkeletonIndex { mesh, bones: count }))
    }

    /// The number of bones with a surface.
    pub fn bone_count(&self) -> usize {
        self.bones
    }

    /// The number of bone triangles.
    pub fn triangle_count(&self) -> usize {
        self.mesh.num_triangles()
    }

    /// `min(d_skel, cap_m)`: the distance, metres, from the segment `q -> p_tar` to the
    /// nearest bone triangle, saturated at `cap_m` (the BVH rules out far segments first).
    pub fn clearance_m(&self, q: &Point3<f64>, p_tar: &Point3<f64>, cap_m: f64) -> f64 {
        let (a, b) = (point_to_parry(q), point_to_parry(p_tar));
        let near = Aabb::new(a.min(b), a.max(b)).loosened(cap_m as f32);
        if self.mesh.bvh().intersect_aabb(&near).next().is_none() {
            return cap_m;
        }
        let segment = Segment::new(a, b);
        match query::distance(&Pose::IDENTITY, &segment, &Pose::IDENTITY, &self.mesh) {
            Ok(d) => f64::from(d.distance).min(cap_m),
            // Segment/TriMesh distance is always supported; should parry ever refuse, count
            // the path as blocked rather than as clear.
            Err(_) => 0.0,
        }
    }
}
