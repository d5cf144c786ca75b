//! The welded, oriented triangle mesh every reader returns.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Point3, Vector3};
use same_schemas::{Frame, Mesh};

use super::{MeshError, RawMesh, SKIN_EXTENT_M, Units};
use crate::convert;

/// A triangle mesh in metres, in the frame of the file it was read from (`world`).
///
/// Invariants, established by [`read`](super::read): at least one triangle; every
/// coordinate finite; every vertex used by a triangle; every triangle indexes three
/// distinct vertices; no two vertices share a position; normals unit, one per vertex.
/// Triangles wind counter-clockwise seen from outside when the mesh is closed (checked by
/// its signed volume); an open mesh keeps the winding of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<Vector3<f64>>,
    closed: bool,
}

impl TriMesh {
    /// Checks, scales, welds and orients what a format reader returned.
    pub(crate) fn from_raw(path: &Path, raw: RawMesh, units: Units) -> Result<Self, MeshError> {
        let n = raw.positions.len();
        for (i, t) in raw.triangles.iter().enumerate() {
            if let Some(&bad) = t.iter().find(|&&c| c >= n as u64) {
                return Err(MeshError::BadIndex {
                    path: path.to_owned(),
                    triangle: i,
                    index: bad,
                    vertices: n,
                });
            }
        }
        if let Some(vertex) = raw
            .positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFinite {
                path: path.to_owned(),
                vertex,
            });
        }
        let (vertices, mut triangles) = weld(&raw, units.metres_per_unit());
        if triangles.is_empty() {
            return Err(MeshError::Empty {
                path: path.to_owned(),
            });
        }
        let closed = is_closed(&triangles);
        if closed && signed_volume(&vertices, &triangles) < 0.0 {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        let normals = vertex_normals(&vertices, &triangles);
        Ok(TriMesh {
            vertices,
            triangles,
            normals,
            closed,
        })
    }

    /// A mesh from vertices (metres) and triangles held in memory, for example a posed body
    /// or the wire [`Mesh`] of an observation; `source` names it in errors. The same checks,
    /// welding and orientation as [`read`](super::read).
    pub fn new(
        source: impl AsRef<Path>,
        vertices: &[Point3<f64>],
        triangles: &[[u32; 3]],
    ) -> Result<Self, MeshError> {
        let raw = RawMesh {
            positions: vertices.iter().map(|p| [p.x, p.y, p.z]).collect(),
            triangles: triangles.iter().map(|t| t.map(u64::from)).collect(),
        };
        Self::from_raw(source.as_ref(), raw, Units::M)
    }

    /// A mesh from the wire type (its vertices and triangles; normals are recomputed).
    pub fn from_schema(source: impl AsRef<Path>, mesh: &Mesh) -> Result<Self, MeshError> {
        let vertices: Vec<Point3<f64>> = mesh
            .vertices
            .iter()
            .map(|v| Point3::from(v.map(f64::from)))
            .collect();
        Self::new(source, &vertices, &mesh.triangles)
    }

    /// Vertices, metres.
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// Triangles, indexing [`vertices`](Self::vertices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Unit outward vertex normals: area-weighted means of the incident face normals.
    pub fn normals(&self) -> &[Vector3<f64>] {
        &self.normals
    }

    /// Whether every edge is shared by exactly two triangles (then the winding was checked).
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Minimum and maximum corners of the axis-aligned bounding box, metres.
    pub fn bounding_box(&self) -> (Point3<f64>, Point3<f64>) {
        let mut lo = self.vertices[0];
        let mut hi = lo;
        for p in &self.vertices {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// Signed volume enclosed, m³ (positive for an outward-wound closed mesh; for an open
    /// mesh the value of the same sum taken about the centroid).
    pub fn signed_volume(&self) -> f64 {
        signed_volume(&self.vertices, &self.triangles)
    }

    /// Total surface area, m².
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| face_normal(&self.vertices, t).norm() / 2.0)
            .sum()
    }

    /// Checks the size of a whole-body skin (see [`super::read_skin`]).
    pub(crate) fn check_skin_scale(&self, path: &Path, units: Units) -> Result<(), MeshError> {
        let (lo, hi) = self.bounding_box();
        let extent_m = (hi - lo).max();
        if SKIN_EXTENT_M.contains(&extent_m) {
            return Ok(());
        }
        let hint = match (units, extent_m > *SKIN_EXTENT_M.end()) {
            (Units::M, true) => "did you mean --units mm?",
            (Units::Mm, false) => "did you mean --units m?",
            _ => "not a whole-body skin in metres or millimetres",
        };
        Err(MeshError::WronglyScaled {
            path: path.to_owned(),
            extent_m,
            units,
            hint,
        })
    }

    /// The mesh as the wire type, in `world`, with its normals.
    pub fn to_schema(&self) -> Mesh {
        let f32x3 = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        Mesh {
            frame: Frame::World,
            vertices: self.vertices.iter().map(|p| f32x3(&p.coords)).collect(),
            triangles: self.triangles.clone(),
            // Rounding to f32 keeps unit length well within the schema's tolerance.
            normals: Some(self.normals.iter().map(f32x3).collect()),
        }
    }

    /// The mesh as a parry3d triangle mesh for distance and projection queries (f32).
    pub fn to_parry(&self) -> Result<parry3d::shape::TriMesh, parry3d::shape::TriMeshBuilderError> {
        parry3d::shape::TriMesh::new(
            self.vertices.iter().map(convert::point_to_parry).collect(),
            self.triangles.clone(),
        )
    }
}

/// Scales to metres, merges vertices of identical position (first occurrence wins, so the
/// result is deterministic), drops triangles that repeat a vertex and removes vertices no
/// triangle uses.
fn weld(raw: &RawMesh, metres_per_unit: f64) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    // `+ 0.0` maps -0.0 to 0.0, so that the two zeros weld.
    let key = |p: &[f64; 3]| p.map(|c| (c + 0.0).to_bits());
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut vertices = Vec::new();
    let mut remap: Vec<Option<u32>> = vec![None; raw.positions.len()];
    let mut triangles = Vec::with_capacity(raw.triangles.len());
    for t in &raw.triangles {
        let mut out = [0u32; 3];
        for (o, &c) in out.iter_mut().zip(t) {
            let c = c as usize;
            *o = *remap[c].get_or_insert_with(|| {
                let p = &raw.positions[c];
                *index.entry(key(p)).or_insert_with(|| {
                    vertices.push(Point3::from(p.map(|x| x * metres_per_unit)));
                    (vertices.len() - 1) as u32
                })
            });
        }
        if out[0] != out[1] && out[1] != out[2] && out[0] != out[2] {
            triangles.push(out);
        }
    }
    // Vertices used only by dropped triangles.
    let mut used = vec![false; vertices.len()];
    for t in &triangles {
        for &c in t {
            used[c as usize] = true;
        }
    }
    if used.iter().all(|&u| u) {
        return (vertices, triangles);
    }
    let mut new_index = vec![0u32; vertices.len()];
    let mut kept = Vec::with_capacity(vertices.len());
    for (i, p) in vertices.into_iter().enumerate() {
        if used[i] {
            new_index[i] = kept.len() as u32;
            kept.push(p);
        }
    }
    for t in &mut triangles {
        for c in t.iter_mut() {
            *c = new_index[*c as usize];
        }
    }
    (kept, triangles)
}

/// Whether every undirected edge belongs to exactly two triangles.
fn is_closed(triangles: &[[u32; 3]]) -> bool {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 3 / 2);
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    edges.values().all(|&c| c == 2)
}

/// `(b − a) × (c − a)`: twice the area times the unit normal of the counter-clockwise face.
fn face_normal(vertices: &[Point3<f64>], t: &[u32; 3]) -> Vector3<f64> {
    let [a, b, c] = t.map(|i| vertices[i as usize]);
    (b - a).cross(&(c - a))
}

/// `Σ (a − o)·((b − o) × (c − o)) / 6` about the centroid `o` (independent of `o` when
/// closed; the centroid keeps round-off small far from the origin).
fn signed_volume(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> f64 {
    let o = vertices.iter().map(|p| p.coords).sum::<Vector3<f64>>() / vertices.len() as f64;
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize].coords - o);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0
}

/// Unit vertex normals of a mesh whose triangles wind counter-clockwise seen from outside:
/// area-weighted means of the incident face normals. A vertex whose incident faces all have
/// zero area, or that no triangle uses, gets the direction from the centroid (or +y at the
/// centroid itself). `vertices` must not be empty and `triangles` must index it.
pub fn vertex_normals(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> Vec<Vector3<f64>> {
    let mut sums = vec![Vector3::zeros(); vertices.len()];
    for t in triangles {
        let n = face_normal(vertices, t);
        for &c in t {
            sums[c as usize] += n;
        }
    }
    let centroid = vertices.iter().map(|p| p.coords).sum::<Vector3<f64>>() / vertices.len() as f64;
    sums.iter()
        .zip(vertices)
        .map(|(s, p)| {
            s.try_normalize(f64::MIN_POSITIVE)
                .or_else(|| (p.coords - centroid).try_normalize(f64::MIN_POSITIVE))
                .unwrap_or_else(Vector3::y)
        })
        .collect()
}
