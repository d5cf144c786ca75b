//! Organ templates `V_temp^local` and their landmarks.
//!
//! An organ's canonical template is, when the committed [`library`] has one, a closed,
//! manifold remesh of an open organ mesh (HuBMAP, TotalSegmentator) of about 8 000 faces;
//! training places it on the reference subject (centroid, RMS size and a rigid ICP) and
//! registers it non-rigidly onto every real subject ([`correspondence`](super::correspondence)),
//! so every instance shares its topology. Meshes made from the ICRP voxels may not be
//! redistributed, so an organ only the ICRP phantoms have ([`library::PARAMETRIC_ORGANS`])
//! gets a parametric template: the moment-matched ellipsoid of the reference subject's organ
//! ([`Template::ellipsoid_of`]; an octahedral sphere of [`ELLIPSOID_LEVEL`] subdivisions,
//! 8 192 faces) centred on the reference centroid, with its axes along the principal axes of
//! the reference vertices (descending variance, right-handed, each axis signed so that its
//! largest component is positive) and semi-axes `√3 σ_a` (a sphere's surface has per-axis
//! standard deviation `r/√3`).
//!
//! Landmarks are defined geometrically on the template ([`LANDMARKS`]): the point
//! `c + f (v* − c)`, where `v*` is the template vertex farthest along an ACS direction `d` and
//! `f` a depth fraction (1 on the surface, < 1 for a hilum-like indentation). `v*` is picked
//! once on the template ([`Template::landmark_vertex`]) and stored by index, so a landmark
//! moves with the (registered, instantiated) mesh.

pub mod decimate;
pub mod library;
pub mod remesh;

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

use serde::{Deserialize, Serialize};

use super::decompose::centroid;

/// Subdivisions of the octahedral sphere of a parametric template (8 192 faces).
pub const ELLIPSOID_LEVEL: usize = 5;

/// Vertices of a parametric template.
pub fn ellipsoid_vertex_count() -> usize {
    4 * 4usize.pow(ELLIPSOID_LEVEL as u32) + 2
}

/// Faces of a parametric template.
pub fn ellipsoid_face_count() -> usize {
    8 * 4usize.pow(ELLIPSOID_LEVEL as u32)
}

/// A landmark rule: organ, location key, ACS direction `d` (+x left, +y superior,
/// +z anterior), depth fraction `f`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkRule {
    pub organ: &'static str,
    pub location: &'static str,
    pub direction: [f64; 3],
    pub depth: f64,
}

const fn rule(
    organ: &'static str,
    location: &'static str,
    direction: [f64; 3],
    depth: f64,
) -> LandmarkRule {
    LandmarkRule {
        organ,
        location,
        direction,
        depth,
    }
}

/// The landmark rules. Medial is toward the midline (−x for left organs, +x for right ones).
pub const LANDMARKS: [LandmarkRule; 14] = [
    rule("liver", "hepatic_dome", [0.0, 1.0, 0.0], 1.0),
    rule("liver", "porta_hepatis", [0.5, -0.6, -0.6], 0.5),
    rule("liver", "gallbladder_fossa", [0.2, -0.7, 0.7], 0.9),
    rule("kidney_left", "upper_pole", [0.0, 1.0, 0.0], 1.0),
    rule("kidney_left", "lower_pole", [0.0, -1.0, 0.0], 1.0),
    rule("kidney_left", "renal_hilum", [-1.0, 0.0, 0.3], 0.5),
    rule("kidney_right", "upper_pole", [0.0, 1.0, 0.0], 1.0),
    rule("kidney_right", "lower_pole", [0.0, -1.0, 0.0], 1.0),
    rule("kidney_right", "renal_hilum", [1.0, 0.0, 0.3], 0.5),
    rule("spleen", "upper_pole", [0.0, 1.0, 0.0], 1.0),
    rule("spleen", "lower_pole", [0.0, -1.0, 0.0], 1.0),
    rule("spleen", "hilum", [-1.0, 0.0, 0.4], 0.5),
    rule("urinary_bladder", "dome", [0.0, 1.0, 0.0], 1.0),
    rule("urinary_bladder", "neck", [0.0, -1.0, -0.3], 1.0),
];

/// A unit icosphere with `level` subdivisions (deterministic vertex order).
pub fn icosphere(level: usize) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    let p = (1.0 + 5f64.sqrt()) / 2.0;
    let v: Vec<Vector3<f64>> = [
        [-1.0, p, 0.0],
        [1.0, p, 0.0],
        [-1.0, -p, 0.0],
        [1.0, -p, 0.0],
        [0.0, -1.0, p],
        [0.0, 1.0, p],
        [0.0, -1.0, -p],
        [0.0, 1.0, -p],
        [p, 0.0, -1.0],
        [p, 0.0, 1.0],
        [-p, 0.0, -1.0],
        [-p, 0.0, 1.0],
    ]
    .iter()
    .map(|c| Vector3::from(*c).normalize())
    .collect();
    let f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    subdivide_sphere(v, f, level)
}

/// A unit octahedral sphere with `level` subdivisions (`8 · 4^level` faces; deterministic).
pub fn octasphere(level: usize) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    let v = vec![
        Vector3::x(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
    ];
    // Counter-clockwise seen from outside.
    let f = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    subdivide_sphere(v, f, level)
}

/// Midpoint subdivision of a unit polyhedron, `level` times, vertices pushed to the sphere.
fn subdivide_sphere(
    mut v: Vec<Vector3<f64>>,
    mut f: Vec<[u32; 3]>,
    level: usize,
) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    for _ in 0..level {
        let mut mid: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        let mut split = |a: u32, b: u32, v: &mut Vec<Vector3<f64>>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push((v[a as usize] + v[b as usize]).normalize());
                (v.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (
                split(a, b, &mut v),
                split(b, c, &mut v),
                split(c, a, &mut v),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}

/// An organ template in the reference ACS, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

/// The parameters of a parametric template: an ellipsoid, metres (statistics of the
/// reference subject's organ; see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ellipsoid {
    pub centre: [f64; 3],
    /// Unit axes, rows, right-handed.
    pub axes: [[f64; 3]; 3],
    /// Semi-axes.
    pub radii: [f64; 3],
}

impl Ellipsoid {
    /// The moment-matched ellipsoid of `points`.
    pub fn of(points: &[Point3<f64>]) -> Self {
        let c = centroid(points);
        let cov = points.iter().fold(Matrix3::zeros(), |acc, p| {
            acc + (p - c) * (p - c).transpose()
        }) / points.len().max(1) as f64;
        let eig = SymmetricEigen::new(cov);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let signed = |i: usize| {
            let e = eig.eigenvectors.column(order[i]).into_owned();
            let k = e.iamax();
            if e[k] < 0.0 { -e } else { e }
        };
        let (e0, e1) = (signed(0), signed(1));
        let axes = [e0, e1, e0.cross(&e1)];
        Ellipsoid {
            centre: c.into(),
            axes: axes.map(|a| a.into()),
            radii: std::array::from_fn(|i| 3f64.sqrt() * eig.eigenvalues[order[i]].max(0.0).sqrt()),
        }
    }

    /// Its surface: an octahedral sphere of [`ELLIPSOID_LEVEL`] subdivisions.
    pub fn mesh(&self) -> Template {
        let (unit, triangles) = octasphere(ELLIPSOID_LEVEL);
        let c = Point3::from(self.centre);
        let axes = self.axes.map(Vector3::from);
        let vertices = unit
            .iter()
            .map(|u| {
                c + axes[0] * (self.radii[0] * u.x)
                    + axes[1] * (self.radii[1] * u.y)
                    + axes[2] * (self.radii[2] * u.z)
            })
            .collect();
        Template {
            vertices,
            triangles,
        }
    }
}

impl Template {
    /// The moment-matched ellipsoid of `reference` (vertices in the reference ACS).
    pub fn ellipsoid_of(reference: &[Point3<f64>]) -> Template {
        Ellipsoid::of(reference).mesh()
    }

    /// The template point of a landmark rule (see the module documentation).
    pub fn landmark(&self, rule: &LandmarkRule) -> Point3<f64> {
        let c = centroid(&self.vertices);
        match self.landmark_vertex(rule) {
            Some(i) => c + (self.vertices[i] - c) * rule.depth,
            None => c,
        }
    }

    /// The index of `v*`, the vertex farthest along the rule's direction from the centroid
    /// (the first of equals); `None` without vertices.
    pub fn landmark_vertex(&self, rule: &LandmarkRule) -> Option<usize> {
        let c = centroid(&self.vertices);
        let d = Vector3::from(rule.direction).normalize();
        let mut best: Option<(usize, f64)> = None;
        for (i, p) in self.vertices.iter().enumerate() {
            let h = (p - c).dot(&d);
            if best.is_none_or(|(_, b)| h > b) {
                best = Some((i, h));
            }
        }
        best.map(|(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::decompose::axis_std;
    use same_schemas::vocab::{LocationKey, OrganKey};

    #[test]
    fn sphere_sizes() {
        let (v, f) = icosphere(2);
        assert_eq!((v.len(), f.len()), (162, 320));
        assert!(v.iter().all(|p| (p.norm() - 1.0).abs() < 1e-12));
        let (v, f) = octasphere(ELLIPSOID_LEVEL);
        assert_eq!(
            (v.len(), f.len()),
            (ellipsoid_vertex_count(), ellipsoid_face_count())
        );
        // Outward winding: the signed volume is positive and close to the ball's.
        let vol: f64 = f
            .iter()
            .map(|t| v[t[0] as usize].dot(&v[t[1] as usize].cross(&v[t[2] as usize])) / 6.0)
            .sum();
        assert!(
            (vol - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.01,
            "{vol}"
        );
    }

    #[test]
    fn ellipsoid_matches_the_moments_of_an_axis_aligned_box() {
        let mut pts = Vec::new();
        for i in -5..=5 {
            for j in -5..=5 {
                for k in -5..=5 {
                    pts.push(Point3::new(
                        0.03 * i as f64,
                        0.01 * j as f64,
                        0.02 * k as f64,
                    ));
                }
            }
        }
        let t = Template::ellipsoid_of(&pts);
        let (want, got) = (axis_std(&pts), axis_std(&t.vertices));
        assert!(
            ((got - want).component_div(&want)).abs().max() < 0.08,
            "{got} vs {want}"
        );
        let top = t.landmark(&LANDMARKS[0]);
        let highest = t
            .vertices
            .iter()
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(top.y, highest);
        assert!(top.y > 0.9 * 3f64.sqrt() * want.y);
    }

    #[test]
    fn every_landmark_is_a_location_of_its_organ() {
        for r in LANDMARKS {
            let organ = OrganKey::new(r.organ).unwrap();
            assert!(
                organ.has_location(&LocationKey::new(r.location).unwrap()),
                "{r:?}"
            );
        }
    }
}
