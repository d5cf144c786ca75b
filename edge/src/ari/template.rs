//! Organ templates `V_temp^local` in the reference ACS and their landmarks.
//!
//! Meshes made from the ICRP voxels may not be redistributed, so the committed template of an
//! organ is a moment-matched ellipsoid of the reference subject's organ: an icosphere
//! ([`ICOSPHERE_LEVEL`] subdivisions, 162 vertices) centred on the reference centroid, with
//! its axes along the principal axes of the reference vertices (descending variance,
//! right-handed, each axis signed so that its largest component is positive) and semi-axes
//! `√3 σ_a` (a sphere's surface has per-axis standard deviation `r/√3`). The same template is
//! used for training and inference, so `c(V_temp)` and `Std_axis(V_temp)` agree exactly.
//!
//! Landmarks are defined geometrically on the template ([`LANDMARKS`]): the point
//! `c + f (v* − c)`, where `v*` is the template vertex farthest along an ACS direction `d` and
//! `f` a depth fraction (1 on the surface, < 1 for a hilum-like indentation). They are stored
//! as template points and move with the template in [`instantiate`](super::instantiate).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

use super::decompose::centroid;

/// Icosphere subdivisions of a template.
pub const ICOSPHERE_LEVEL: usize = 2;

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
    let mut v: Vec<Vector3<f64>> = [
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
    let mut f: Vec<[u32; 3]> = vec![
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

impl Template {
    /// The moment-matched ellipsoid of `reference` (vertices in the reference ACS).
    pub fn ellipsoid_of(reference: &[Point3<f64>]) -> Template {
        let c = centroid(reference);
        let cov = reference.iter().fold(Matrix3::zeros(), |acc, p| {
            acc + (p - c) * (p - c).transpose()
        }) / reference.len().max(1) as f64;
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
        let radii: [f64; 3] =
            std::array::from_fn(|i| 3f64.sqrt() * eig.eigenvalues[order[i]].max(0.0).sqrt());
        let (unit, triangles) = icosphere(ICOSPHERE_LEVEL);
        let vertices = unit
            .iter()
            .map(|u| {
                c + axes[0] * (radii[0] * u.x)
                    + axes[1] * (radii[1] * u.y)
                    + axes[2] * (radii[2] * u.z)
            })
            .collect();
        Template {
            vertices,
            triangles,
        }
    }

    /// The template point of a landmark rule (see the module documentation).
    pub fn landmark(&self, rule: &LandmarkRule) -> Point3<f64> {
        let c = centroid(&self.vertices);
        let d = Vector3::from(rule.direction).normalize();
        let far = self
            .vertices
            .iter()
            .max_by(|a, b| (*a - c).dot(&d).total_cmp(&(*b - c).dot(&d)))
            .copied()
            .unwrap_or(c);
        c + (far - c) * rule.depth
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::decompose::axis_std;
    use same_schemas::vocab::{LocationKey, OrganKey};

    #[test]
    fn icosphere_sizes() {
        let (v, f) = icosphere(2);
        assert_eq!((v.len(), f.len()), (162, 320));
        assert!(v.iter().all(|p| (p.norm() - 1.0).abs() < 1e-12));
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
