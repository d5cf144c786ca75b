//! A partial field of view: the region an observed skin was cut to, such as the box of a CT
//! volume that images only the abdomen.
//!
//! A skin meshed from such a volume is closed by flat *caps* where the volume ends: they are
//! not skin. Under a [`FieldOfView`] the fit ([`FitOptions::field_of_view`](super::FitOptions))
//!
//! * drops from `E_s2m` the observed vertices on a cap: those less than
//!   [`FieldOfView::cap_tolerance_m`] inside a cut plane (or outside it);
//! * keeps in `E_m2s` only the model vertices at least that deep inside every cut plane,
//!   whose closest observed point is not on a cap either (re-evaluated at every
//!   correspondence update, as the body moves);
//! * starts from the given orientation ([`InitialOrientation::Given`](super::InitialOrientation),
//!   a CT's frame is known) and places the model's mid-hip (the midpoint of the heads of
//!   `upperleg01.L` and `upperleg01.R`) at [`FieldOfView::mid_hip`], for instance the midpoint
//!   of the femoral heads: bounding-box centres and principal axes of a slab say nothing
//!   about where the body is.
//!
//! The region is the intersection of the half-spaces of its [`CutPlane`]s (a slab is two, a
//! volume's box six), in `world`, metres.

use nalgebra::{Point3, Unit, Vector3};

use super::FitError;

/// One side of a field of view: the half-space `(p − point) · inward ≥ 0` is inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutPlane {
    point: Point3<f64>,
    inward: Unit<Vector3<f64>>,
}

impl CutPlane {
    /// The plane through `point` (`world`, metres) whose inside is towards `inward` (any
    /// non-zero length).
    pub fn new(point: Point3<f64>, inward: Vector3<f64>) -> Result<Self, FitError> {
        if !point.iter().chain(inward.iter()).all(|c| c.is_finite()) {
            return Err(FitError::FieldOfView(format!(
                "cut plane through {point} towards {inward} is not finite"
            )));
        }
        let inward = Unit::try_new(inward, 1e-12).ok_or_else(|| {
            FitError::FieldOfView("a cut plane's inward normal has zero length".into())
        })?;
        Ok(CutPlane { point, inward })
    }

    /// How far `p` lies inside the plane, metres (negative outside).
    pub fn depth(&self, p: &Point3<f64>) -> f64 {
        (p - self.point).dot(&self.inward)
    }

    pub fn point(&self) -> Point3<f64> {
        self.point
    }

    pub fn inward(&self) -> Vector3<f64> {
        self.inward.into_inner()
    }
}

/// The region an observed skin was cut to, with the fit's start in it (see the module
/// documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldOfView {
    planes: Vec<CutPlane>,
    cap_tolerance_m: f64,
    mid_hip: Point3<f64>,
}

impl FieldOfView {
    /// A region bounded by `planes` (at least one); points less than `cap_tolerance_m`
    /// (finite, > 0) inside one of them are on a cap; the model's mid-hip starts at
    /// `mid_hip`, which must lie inside the region.
    pub fn new(
        planes: Vec<CutPlane>,
        cap_tolerance_m: f64,
        mid_hip: Point3<f64>,
    ) -> Result<Self, FitError> {
        if planes.is_empty() {
            return Err(FitError::FieldOfView("no cut plane".into()));
        }
        if !(cap_tolerance_m.is_finite() && cap_tolerance_m > 0.0) {
            return Err(FitError::FieldOfView(format!(
                "cap tolerance {cap_tolerance_m} m must be finite and > 0"
            )));
        }
        let fov = FieldOfView {
            planes,
            cap_tolerance_m,
            mid_hip,
        };
        if !(mid_hip.iter().all(|c| c.is_finite()) && fov.depth(&mid_hip) > 0.0) {
            return Err(FitError::FieldOfView(format!(
                "the starting mid-hip {mid_hip} is not inside the field of view"
            )));
        }
        Ok(fov)
    }

    /// The slab `lo ≤ (p · axis) ≤ hi` along the unit direction of `axis` (metres along it).
    pub fn slab(
        axis: Vector3<f64>,
        lo: f64,
        hi: f64,
        cap_tolerance_m: f64,
        mid_hip: Point3<f64>,
    ) -> Result<Self, FitError> {
        let unit = Unit::try_new(axis, 1e-12)
            .ok_or_else(|| FitError::FieldOfView("the slab axis has zero length".into()))?;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(FitError::FieldOfView(format!(
                "slab [{lo}, {hi}] m is empty or not finite"
            )));
        }
        let a = unit.into_inner();
        Self::new(
            vec![
                CutPlane::new(Point3::from(a * lo), a)?,
                CutPlane::new(Point3::from(a * hi), -a)?,
            ],
            cap_tolerance_m,
            mid_hip,
        )
    }

    pub fn planes(&self) -> &[CutPlane] {
        &self.planes
    }

    pub fn cap_tolerance_m(&self) -> f64 {
        self.cap_tolerance_m
    }

    pub fn mid_hip(&self) -> Point3<f64> {
        self.mid_hip
    }

    /// How far `p` lies inside the region, metres: its least depth over the cut planes
    /// (negative outside).
    pub fn depth(&self, p: &Point3<f64>) -> f64 {
        self.planes
            .iter()
            .map(|c| c.depth(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether `p` lies inside the region and off its caps: at least
    /// [`cap_tolerance_m`](Self::cap_tolerance_m) inside every cut plane.
    pub fn interior(&self, p: &Point3<f64>) -> bool {
        self.depth(p) >= self.cap_tolerance_m
    }
}

/// Synthetic partial fields of view for tests.
#[cfg(test)]
pub(crate) mod test_support {
    use std::collections::BTreeMap;

    use nalgebra::Point3;

    /// The triangles of a skin whose vertices all lie in the slab `lo ≤ y ≤ hi`, closed at
    /// each slab plane by a flat cap: a fan from a vertex on the plane (the mean of the
    /// cut's border vertices, projected) to every border edge within `band` of it. Returns
    /// the vertices the triangles use and the triangles.
    pub fn slab_skin(
        vertices: &[Point3<f64>],
        triangles: &[[u32; 3]],
        lo: f64,
        hi: f64,
        band: f64,
    ) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let inside = |v: u32| (lo..=hi).contains(&vertices[v as usize].y);
        let kept: Vec<[u32; 3]> = triangles
            .iter()
            .filter(|t| t.iter().all(|&v| inside(v)))
            .copied()
            .collect();
        let mut edges: BTreeMap<(u32, u32), (usize, [u32; 2])> = BTreeMap::new();
        for t in &kept {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let e = edges.entry((a.min(b), a.max(b))).or_insert((0, [a, b]));
                e.0 += 1;
            }
        }
        let border: Vec<[u32; 2]> = edges
            .values()
            .filter(|(n, _)| *n == 1)
            .map(|(_, e)| *e)
            .collect();
        let mut out_v = vertices.to_vec();
        let mut out_t = kept;
        for plane in [lo, hi] {
            let near: Vec<[u32; 2]> = border
                .iter()
                .filter(|e| {
                    e.iter()
                        .all(|&v| (vertices[v as usize].y - plane).abs() <= band)
                })
                .copied()
                .collect();
            if near.is_empty() {
                continue;
            }
            let mut centre = near
                .iter()
                .map(|e| (vertices[e[0] as usize].coords + vertices[e[1] as usize].coords) / 2.0)
                .sum::<nalgebra::Vector3<f64>>()
                / near.len() as f64;
            centre.y = plane;
            let c = out_v.len() as u32;
            out_v.push(Point3::from(centre));
            for [a, b] in near {
                out_t.push([b, a, c]);
            }
        }
        // Only the vertices the triangles use.
        let mut map = vec![u32::MAX; out_v.len()];
        let mut vertices_used = Vec::new();
        for t in &mut out_t {
            for v in t.iter_mut() {
                if map[*v as usize] == u32::MAX {
                    map[*v as usize] = vertices_used.len() as u32;
                    vertices_used.push(out_v[*v as usize]);
                }
                *v = map[*v as usize];
            }
        }
        (vertices_used, out_t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slab_has_two_caps_and_an_interior() {
        let fov = FieldOfView::slab(
            Vector3::y() * 2.0,
            0.1,
            0.4,
            0.01,
            Point3::new(0.0, 0.2, 0.0),
        )
        .unwrap();
        assert_eq!(fov.planes().len(), 2);
        assert!(fov.interior(&Point3::new(5.0, 0.25, -3.0)));
        // On the caps (within 1 cm of a plane, or outside).
        for y in [0.105, 0.395, 0.05, 0.5] {
            assert!(!fov.interior(&Point3::new(0.0, y, 0.0)), "y = {y}");
        }
        assert!((fov.depth(&Point3::new(0.0, 0.12, 0.0)) - 0.02).abs() < 1e-12);
    }

    #[test]
    fn bad_regions_are_typed_errors() {
        let hip = Point3::new(0.0, 0.2, 0.0);
        assert!(FieldOfView::slab(Vector3::y(), 0.4, 0.1, 0.01, hip).is_err());
        assert!(FieldOfView::slab(Vector3::zeros(), 0.1, 0.4, 0.01, hip).is_err());
        assert!(FieldOfView::slab(Vector3::y(), 0.1, 0.4, 0.0, hip).is_err());
        assert!(
            FieldOfView::slab(Vector3::y(), 0.1, 0.4, 0.01, Point3::new(0.0, 0.9, 0.0)).is_err()
        );
        assert!(FieldOfView::new(Vec::new(), 0.01, hip).is_err());
        assert!(CutPlane::new(Point3::new(f64::NAN, 0.0, 0.0), Vector3::y()).is_err());
    }
}
