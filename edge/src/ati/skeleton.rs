//! [`SkeletonIndex`]: the predicted skeletal surface `M_skel` (all bone meshes in one BVH,
//! built once per observation) and the clearance `d_skel` of a probe entry segment.

use nalgebra::Point3;
use parry3d::bounding_volume::Aabb;
use parry3d::partitioning::{Bvh, BvhBuildStrategy, BvhNode, TraversalAction};
use same_schemas::geometry::expect_frame;
use same_schemas::{BoneState, Frame, Validate};

use super::distance::segment_triangle;
use super::error::AtiError;
use crate::convert::point_to_parry;

/// The union of the bone surfaces of one observation in `world`: a BVH over every bone
/// triangle and the triangles' corners in `f64`, built once per observation.
///
/// Bones are surfaces here: `d_skel` is the distance to the nearest bone triangle, so open
/// bone meshes are fine.
#[derive(Debug, Clone)]
pub struct SkeletonIndex {
    bvh: Bvh,
    triangles: Vec<[Point3<f64>; 3]>,
    bones: usize,
}

impl SkeletonIndex {
    /// Merges the meshes of `bones` (frame `world`) into one BVH; `None` when no bone has a
    /// triangle (then `s_skel = 1` and `no_skeleton` is flagged).
    pub fn new(bones: &[BoneState]) -> Result<Option<Self>, AtiError> {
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
            let vertex = |k: u32| {
                let v = bone.mesh.vertices[k as usize];
                Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
            };
            triangles.extend(bone.mesh.triangles.iter().map(|t| t.map(vertex)));
            count += 1;
        }
        if triangles.is_empty() {
            return Ok(None);
        }
        let leaves = triangles.iter().enumerate().map(|(i, t)| {
            let [a, b, c] = t.map(|p| point_to_parry(&p));
            (i, Aabb::new(a.min(b).min(c), a.max(b).max(c)))
        });
        Ok(Some(SkeletonIndex {
            bvh: Bvh::from_iter(BvhBuildStrategy::Binned, leaves),
            triangles,
            bones: count,
        }))
    }

    /// The number of bones with a surface.
    pub fn bone_count(&self) -> usize {
        self.bones
    }

    /// The number of bone triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// `min(d_skel, cap_m)`: the distance, metres, from the segment `q -> p_tar` to the
    /// nearest bone triangle, saturated at `cap_m`.
    ///
    /// A depth-first BVH traversal keeps the best distance `d` found so far (starting at
    /// `cap_m`) and prunes every node whose box, grown by `d`, the segment misses (the grown
    /// box contains every point within `d` of the node); leaves get the exact `f64`
    /// segment–triangle distance, and a crossing ends the search at zero.
    pub fn clearance_m(&self, q: &Point3<f64>, p_tar: &Point3<f64>, cap_m: f64) -> f64 {
        let slab = SegmentSlab::new(q, p_tar);
        let mut best = cap_m;
        self.bvh.traverse(|node: &BvhNode| {
            // f32 boxes: grow by a little more than `best` so that rounding never prunes.
            if !slab.meets(node, (best * (1.0 + 1e-6) + 1e-6) as f32) {
                return TraversalAction::Prune;
            }
            if let Some(leaf) = node.leaf_data() {
                let d = segment_triangle(q, p_tar, &self.triangles[leaf as usize]);
                if d < best {
                    best = d;
                    if best <= 0.0 {
                        return TraversalAction::EarlyExit;
                    }
                }
            }
            TraversalAction::Continue
        });
        best.max(0.0)
    }
}

/// A segment `a + t (b − a)`, `t ∈ [0, 1]`, prepared for slab tests against boxes (`f32`,
/// like parry's BVH).
struct SegmentSlab {
    origin: [f32; 3],
    delta: [f32; 3],
}

impl SegmentSlab {
    fn new(a: &Point3<f64>, b: &Point3<f64>) -> Self {
        let d = b - a;
        SegmentSlab {
            origin: [a.x as f32, a.y as f32, a.z as f32],
            delta: [d.x as f32, d.y as f32, d.z as f32],
        }
    }

    /// Whether the segment meets `node`'s box grown by `margin` on every side.
    fn meets(&self, node: &BvhNode, margin: f32) -> bool {
        let (mins, maxs) = (node.mins(), node.maxs());
        let (mut t0, mut t1) = (0.0_f32, 1.0_f32);
        for axis in 0..3 {
            let (lo, hi) = (mins[axis] - margin, maxs[axis] + margin);
            let (o, d) = (self.origin[axis], self.delta[axis]);
            if d == 0.0 {
                if o < lo || o > hi {
                    return false;
                }
                continue;
            }
            let (ta, tb) = ((lo - o) / d, (hi - o) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
            if t0 > t1 {
                return false;
            }
        }
        true
    }
}
