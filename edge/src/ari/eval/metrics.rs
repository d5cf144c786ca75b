//! The paper's ARI metrics (Results, "Anatomical Representation Instantiation" table), for
//! one predicted organ against the subject's true organ, both in `world` (metres):
//!
//! * **centroid error**: `‖ĉ − c‖`, with `c` the vertex centroid of the true surface (the
//!   quantity the prior is trained on) and `ĉ` the predicted centroid;
//! * **per-axis error**: `|ĉ − c|` along the subject's true ACS axes (x left, y superior,
//!   z anterior);
//! * **scale error**: the bounding-box extent relative error, the mean over the three ACS
//!   axes of `|ê_a − e_a| / e_a`, with `e` the extent of the axis-aligned box (in the true
//!   ACS) of the true surface's vertices and `ê` that of the predicted surface's;
//! * **support IoU**: the intersection over union of those two boxes' volumes;
//! * **target-in-organ inclusion at 10 mm** (liver): a predicted target point counts when
//!   it lies inside the true organ (its label volume) or within the tolerance of the true
//!   surface (distance to the nearest true-surface vertex; marching-cubes vertices are
//!   about a voxel apart, so this overestimates the distance by at most about 1 mm).

use nalgebra::{Point3, Vector3};
use same_schemas::OrganKey;

use crate::ati::eval::phantom::{Phantom, Tissue};
use crate::body::Acs;

/// An axis-aligned box in a subject's ACS, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcsBox {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl AcsBox {
    /// The box of `points` (`world`) in the axes of `acs`; `None` without points.
    pub fn of(points: impl IntoIterator<Item = Point3<f64>>, acs: &Acs) -> Option<Self> {
        let mut it = points.into_iter().map(|p| acs.to_local(&p));
        let first = it.next()?;
        let (min, max) = it.fold((first, first), |(lo, hi), p| (lo.inf(&p), hi.sup(&p)));
        Some(AcsBox { min, max })
    }

    pub fn extent(&self) -> Vector3<f64> {
        self.max - self.min
    }

    pub fn volume(&self) -> f64 {
        self.extent().map(|e| e.max(0.0)).product()
    }

    /// Intersection over union of the two boxes' volumes (0 when both are empty).
    pub fn iou(&self, other: &AcsBox) -> f64 {
        let lo = self.min.sup(&other.min);
        let hi = self.max.inf(&other.max);
        let inter = (hi - lo).map(|e| e.max(0.0)).product();
        let union = self.volume() + other.volume() - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// The mean over the axes of `|ê − e| / e` (`self` is the truth). Axes of zero true
    /// extent are left out.
    pub fn extent_relative_error(&self, predicted: &AcsBox) -> f64 {
        let (t, p) = (self.extent(), predicted.extent());
        let terms: Vec<f64> = (0..3)
            .filter(|&a| t[a] > 0.0)
            .map(|a| (p[a] - t[a]).abs() / t[a])
            .collect();
        terms.iter().sum::<f64>() / terms.len().max(1) as f64
    }
}

/// The scores of one predicted organ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrganScore {
    /// Metres.
    pub centroid_error_m: f64,
    /// `|ĉ − c|` per ACS axis, metres.
    pub axis_error_m: Vector3<f64>,
    /// Fraction (0.1 = 10 %).
    pub scale_error: f64,
    pub support_iou: f64,
}

/// The true organ of a test subject, `world`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueOrgan {
    pub centroid: Point3<f64>,
    pub vertices: Vec<Point3<f64>>,
    pub bounds: AcsBox,
}

impl TrueOrgan {
    /// `None` for an empty surface.
    pub fn new(vertices: Vec<Point3<f64>>, acs: &Acs) -> Option<Self> {
        let bounds = AcsBox::of(vertices.iter().copied(), acs)?;
        Some(TrueOrgan {
            centroid: crate::ari::decompose::centroid(&vertices),
            vertices,
            bounds,
        })
    }

    /// Scores a prediction: its centroid and surface vertices (`world`); `None` for an
    /// empty predicted surface.
    pub fn score(
        &self,
        centroid: &Point3<f64>,
        vertices: impl IntoIterator<Item = Point3<f64>>,
        acs: &Acs,
    ) -> Option<OrganScore> {
        let predicted = AcsBox::of(vertices, acs)?;
        let d = acs.axes.inverse() * (centroid - self.centroid);
        Some(OrganScore {
            centroid_error_m: d.norm(),
            axis_error_m: d.abs(),
            scale_error: self.bounds.extent_relative_error(&predicted),
            support_iou: self.bounds.iou(&predicted),
        })
    }

    /// The distance from `p` to the nearest true-surface vertex, metres.
    pub fn surface_distance(&self, p: &Point3<f64>) -> f64 {
        self.vertices
            .iter()
            .map(|v| (v - p).norm_squared())
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }

    /// Whether `p` lies in `organ` of `phantom` or within `tolerance_m` of the true surface.
    pub fn includes(
        &self,
        phantom: &Phantom,
        organ: OrganKey,
        p: &Point3<f64>,
        tolerance_m: f64,
    ) -> bool {
        phantom.tissue(p, organ, &Vector3::zeros()) == Tissue::Target
            || self.surface_distance(p) <= tolerance_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, UnitQuaternion};

    fn identity_acs() -> Acs {
        Acs {
            origin: Point3::origin(),
            axes: Rotation3::identity(),
        }
    }

    #[test]
    fn boxes_of_known_overlap() {
        let acs = identity_acs();
        let a = AcsBox::of([Point3::origin(), Point3::new(2.0, 1.0, 1.0)], &acs).unwrap();
        let b = AcsBox::of(
            [Point3::new(1.0, 0.0, 0.0), Point3::new(3.0, 1.0, 1.0)],
            &acs,
        )
        .unwrap();
        // Intersection 1 of union 3.
        assert!((a.iou(&b) - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(a.iou(&a), 1.0);
        let far = AcsBox::of(
            [Point3::new(5.0, 5.0, 5.0), Point3::new(6.0, 6.0, 6.0)],
            &acs,
        )
        .unwrap();
        assert_eq!(a.iou(&far), 0.0);
        // Extents (2, 1, 1) against (2, 1, 1) and (3, 1.5, 1): errors 0 and (0.5 + 0.5 + 0) / 3.
        assert_eq!(a.extent_relative_error(&b), 0.0);
        let c = AcsBox::of([Point3::origin(), Point3::new(3.0, 1.5, 1.0)], &acs).unwrap();
        assert!((a.extent_relative_error(&c) - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn centroid_error_is_taken_in_the_acs_axes() {
        // An ACS rotated 90° about +z: world +x is the subject's −y.
        let acs = Acs {
            origin: Point3::new(1.0, 0.0, 0.0),
            axes: Rotation3::from(UnitQuaternion::from_euler_angles(
                0.0,
                0.0,
                std::f64::consts::FRAC_PI_2,
            )),
        };
        let truth = TrueOrgan::new(
            vec![Point3::new(0.0, 0.0, 0.0), Point3::new(0.02, 0.0, 0.0)],
            &acs,
        )
        .unwrap();
        let shifted = Point3::new(0.01 + 0.003, 0.0, 0.004);
        let s = truth
            .score(
                &shifted,
                truth
                    .vertices
                    .iter()
                    .map(|v| v + Vector3::new(0.003, 0.0, 0.004)),
                &acs,
            )
            .unwrap();
        assert!((s.centroid_error_m - 0.005).abs() < 1e-15);
        assert!((s.axis_error_m - Vector3::new(0.0, 0.003, 0.004)).norm() < 1e-15);
        assert!(s.scale_error.abs() < 1e-12);
        assert!((truth.surface_distance(&Point3::new(0.02, 0.0, 0.01)) - 0.01).abs() < 1e-15);
    }
}
