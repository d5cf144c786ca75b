//! The probe pose at a contact: the TCP at `q`, probe axis (+z) along `r(q)` within the tilt
//! limit of `−n(q)`, marker (+x) set by the view plane.

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3,
};

/// The smallest component of a marker preference across the probe axis for it to be used
/// (sine of about 6°); below it the next preference is taken.
const MIN_MARKER_SIN: f64 = 0.1;

/// A probe pose and its tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbePose {
    /// The TCP in `world`: origin at the contact, +z the probe axis into the patient, +x
    /// toward the orientation marker, +y = z × x.
    pub pose: Isometry3<f64>,
    /// The angle between the probe axis and `−n(q)`, radians.
    pub tilt_rad: f64,
}

/// The probe axis: `r` when it is within `max_tilt_rad` of `−n`, otherwise `−n` turned toward
/// `r` by exactly `max_tilt_rad` (in the plane of `−n` and `r`).
pub fn probe_axis(
    normal: &Unit<Vector3<f64>>,
    ray: &Unit<Vector3<f64>>,
    max_tilt_rad: f64,
) -> Unit<Vector3<f64>> {
    let inward = -*normal;
    let tilt = inward.dot(ray).clamp(-1.0, 1.0).acos();
    if tilt <= max_tilt_rad {
        return *ray;
    }
    match Unit::try_new(
        ray.into_inner() - inward.into_inner() * inward.dot(ray),
        1e-12,
    ) {
        Some(w) => Unit::new_normalize(
            inward.into_inner() * max_tilt_rad.cos() + w.into_inner() * max_tilt_rad.sin(),
        ),
        None => inward,
    }
}

/// The pose at `contact` for the unit `normal` and `ray`, with the marker along the first of
/// `markers` (unit, `world`) that is not nearly parallel to the probe axis, projected
/// across it.
pub fn probe_pose(
    contact: &Point3<f64>,
    normal: &Unit<Vector3<f64>>,
    ray: &Unit<Vector3<f64>>,
    markers: &[Vector3<f64>],
    max_tilt_rad: f64,
) -> ProbePose {
    let z = probe_axis(normal, ray, max_tilt_rad);
    let across = |m: &Vector3<f64>| Unit::try_new(m - z.into_inner() * z.dot(m), MIN_MARKER_SIN);
    let x = markers
        .iter()
        .find_map(across)
        .unwrap_or_else(|| super::candidates::perpendicular_basis(&z).0);
    let y = z.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        x.into_inner(),
        y,
        z.into_inner(),
    ]));
    ProbePose {
        pose: Isometry3::from_parts(
            Translation3::from(contact.coords),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        tilt_rad: (-normal.dot(&z)).clamp(-1.0, 1.0).acos(),
    }
}
