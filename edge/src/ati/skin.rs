//! [`SkinIndex`]: the skin surface `M_skin` with its BVH, built once per observation and shared
//! by every target: first ray hits with outward normals, and point containment.

use nalgebra::{Point3, Unit, Vector3};
use parry3d::query::{PointQuery, Ray};
use parry3d::shape::{TriMesh, TriMeshFlags};
use same_schemas::geometry::expect_frame;
use same_schemas::{Frame, Mesh, Validate};

use super::distance::ray_triangle;
use super::error::AtiError;
use crate::convert::{point_to_parry, to_parry};

/// A ray's first intersection with the skin, `world`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkinHit {
    /// The hit point `q` on the skin.
    pub point: Point3<f64>,
    /// Outward unit normal `n(q)`: the barycentric blend of the vertex normals, or the
    /// triangle's own normal where the blend does not face outward.
    pub normal: Unit<Vector3<f64>>,
    /// Distance from the ray origin to `point`, metres.
    pub distance_m: f64,
    /// The index of the triangle hit.
    pub triangle: u32,
}

/// A closed, consistently wound, outward-oriented skin mesh in `world`, with its BVH.
///
/// Construction checks the mesh (schema rules, no degenerate triangle, every edge shared by
/// exactly two triangles in opposite directions, positive signed volume), so every query
/// on a `SkinIndex` is well defined. Vertex normals are the mesh's own when it has them,
/// otherwise the area-weighted means of the adjacent triangle normals.
#[derive(Debug, Clone)]
pub struct SkinIndex {
    mesh: TriMesh,
    triangles: Vec<[u32; 3]>,
    /// The corners of every triangle, precomputed for the ray tests.
    corners: Vec<[Point3<f64>; 3]>,
    face_normals: Vec<Unit<Vector3<f64>>>,
    vertex_normals: Vec<Vector3<f64>>,
    volume_m3: f64,
}

impl SkinIndex {
    /// Checks `skin` (frame `world`, outward CCW winding) and builds its BVH.
    pub fn new(skin: &Mesh) -> Result<Self, AtiError> {
        skin.validate().map_err(AtiError::SkinSchema)?;
        expect_frame(skin.frame, Frame::World)
            .map_err(|e| AtiError::SkinSchema(e.in_field("frame")))?;
        if skin.triangles.is_empty() {
            return Err(AtiError::EmptySkin);
        }
        let vertices: Vec<Point3<f64>> = skin
            .vertices
            .iter()
            .map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
            .collect();
        check_topology(&skin.triangles)?;
        let mut face_normals = Vec::with_capacity(skin.triangles.len());
        let mut area_weighted = vec![Vector3::zeros(); vertices.len()];
        for (i, t) in skin.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|k| vertices[k as usize]);
            let cross = (b - a).cross(&(c - a));
            let area_m2 = 0.5 * cross.norm();
            let normal = Unit::try_new(cross, 0.0).filter(|_| area_m2 > 0.0).ok_or(
                AtiError::DegenerateSkinTriangle {
                    triangle: i,
                    area_m2,
                },
            )?;
            for &k in t {
                area_weighted[k as usize] += cross;
            }
            face_normals.push(normal);
        }
        let origin = vertices[skin.triangles[0][0] as usize];
        let volume_m3: f64 = skin
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| vertices[k as usize] - origin);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        if volume_m3.is_nan() || volume_m3 <= 0.0 {
            return Err(AtiError::InvertedSkin { volume_m3 });
        }
        let vertex_normals = match &skin.normals {
            Some(given) => given
                .iter()
                .map(|n| Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2])))
                .collect(),
            None => area_weighted
                .iter()
                .map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros))
                .collect(),
        };
        let mesh = TriMesh::with_flags(
            vertices.iter().map(point_to_parry).collect(),
            skin.triangles.clone(),
            TriMeshFlags::ORIENTED,
        )
        .map_err(|_| AtiError::EmptySkin)?;
        Ok(SkinIndex {
            mesh,
            corners: skin
                .triangles
                .iter()
                .map(|t| t.map(|k| vertices[k as usize]))
                .collect(),
            triangles: skin.triangles.clone(),
            face_normals,
            vertex_normals,
            volume_m3,
        })
    }

    /// The number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The enclosed volume, m^3 (positive: the skin is outward-oriented).
    pub fn volume_m3(&self) -> f64 {
        self.volume_m3
    }

    /// The first intersection of the ray `origin + lambda * direction`, `lambda >= 0`, with
    /// the skin, or `None` when the ray never meets it.
    pub fn first_hit(
        &self,
        origin: &Point3<f64>,
        direction: &Unit<Vector3<f64>>,
    ) -> Option<SkinHit> {
        self.first_hit_within(origin, direction, f64::INFINITY)
    }

    /// The first intersection of the ray with the skin at `lambda <= max_m` (metres), or
    /// `None` when there is none that near.
    ///
    /// parry's BVH orders the boxes (its SIMD slab test, best first); each leaf is the exact
    /// `f64` Möller–Trumbore test of its triangle, so `point` lies on the skin to `f64`
    /// precision.
    pub fn first_hit_within(
        &self,
        origin: &Point3<f64>,
        direction: &Unit<Vector3<f64>>,
        max_m: f64,
    ) -> Option<SkinHit> {
        let ray = Ray::new(point_to_parry(origin), to_parry(direction));
        // A box bound a little beyond `max_m` (f32), the exact bound checked in f64 below.
        let bound = (max_m * (1.0 + 1e-6) + 1e-6).min(f64::from(f32::MAX)) as f32;
        let (triangle, _) = self.mesh.bvh().cast_ray(&ray, bound, |leaf, _| {
            let corners = self.corners.get(leaf as usize)?;
            ray_triangle(origin, direction, corners).map(|t| t as f32)
        })?;
        let index = usize::try_from(triangle).ok()?;
        let distance_m = ray_triangle(origin, direction, self.corners.get(index)?)?;
        if distance_m > max_m {
            return None;
        }
        let point = origin + direction.into_inner() * distance_m;
        Some(SkinHit {
            point,
            normal: self.normal_at(index, &point),
            distance_m,
            triangle,
        })
    }

    /// Whether `p` lies inside the skin (parry's pseudo-normal containment test).
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        self.mesh.contains_local_point(point_to_parry(p))
    }

    /// The outward normal at `p` on `triangle`: barycentric blend of the vertex normals,
    /// falling back to the face normal where the blend does not point outward.
    fn normal_at(&self, triangle: usize, p: &Point3<f64>) -> Unit<Vector3<f64>> {
        let face = self.face_normals[triangle];
        let [a, b, c] = self.corners[triangle];
        let weights = barycentric(&a, &b, &c, p);
        let blend: Vector3<f64> = self.triangles[triangle]
            .iter()
            .zip(weights)
            .map(|(&k, w)| self.vertex_normals[k as usize] * w)
            .sum();
        Unit::try_new(blend, 1e-9)
            .filter(|n| n.dot(&face) > 0.0)
            .unwrap_or(face)
    }
}

/// Barycentric weights of `p` (projected onto the triangle's plane), clamped to the triangle.
fn barycentric(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>, p: &Point3<f64>) -> [f64; 3] {
    let (e0, e1, ep) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (e0.dot(&e0), e0.dot(&e1), e1.dot(&e1));
    let (d20, d21) = (ep.dot(&e0), ep.dot(&e1));
    let denom = d00 * d11 - d01 * d01;
    let v = ((d11 * d20 - d01 * d21) / denom).clamp(0.0, 1.0);
    let w = ((d00 * d21 - d01 * d20) / denom).clamp(0.0, 1.0);
    let sum = v + w;
    let (v, w) = if sum > 1.0 {
        (v / sum, w / sum)
    } else {
        (v, w)
    };
    [1.0 - v - w, v, w]
}

/// Every edge must appear exactly once in each direction: once means an open boundary, twice
/// in the same direction means non-manifold or inconsistent winding.
fn check_topology(triangles: &[[u32; 3]]) -> Result<(), AtiError> {
    let mut edges: Vec<(u32, u32)> = triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .collect();
    edges.sort_unstable();
    let repeated = edges.windows(2).filter(|w| w[0] == w[1]).count();
    let self_loops = edges.iter().filter(|(a, b)| a == b).count();
    if repeated + self_loops > 0 {
        return Err(AtiError::NonManifoldSkin {
            edges: repeated + self_loops,
        });
    }
    let boundary_edges = edges
        .iter()
        .filter(|(a, b)| edges.binary_search(&(*b, *a)).is_err())
        .count();
    if boundary_edges > 0 {
        return Err(AtiError::OpenSkin { boundary_edges });
    }
    Ok(())
}
