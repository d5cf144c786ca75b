//! The subject's anatomical coordinate system (ACS), built from stable rig joints.

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use same_schemas::{Frame, Quaternion, Rig, Transform};

use super::error::BodyError;
use super::transform::JointTransform;

/// Joints whose heads define the ACS: the hip joints and the shoulder joints.
pub const HIP_LEFT: &str = "upperleg01.L";
pub const HIP_RIGHT: &str = "upperleg01.R";
pub const SHOULDER_LEFT: &str = "upperarm01.L";
pub const SHOULDER_RIGHT: &str = "upperarm01.R";

/// Shortest axis cue accepted, metres.
const MIN_CUE_M: f64 = 1e-6;

/// A body-centric ACS: origin `o` and orthonormal axes `e_x` (subject's left), `e_y`
/// (superior), `e_z` (anterior), right-handed, expressed in the frame of the rig it was
/// built from.
///
/// From the heads of the hip joints `h_L`, `h_R` (`upperleg01.L/R`) and of the shoulder
/// joints `s_L`, `s_R` (`upperarm01.L/R`):
///
/// * `o = (h_L + h_R) / 2` (mid-hip);
/// * `u = (s_L + s_R) / 2 − o` (the trunk's long axis) and `a = (h_L − h_R) + (s_L − s_R)`
///   (lateral, toward the subject's left);
/// * Gram–Schmidt with the long axis first: `e_y = u / ‖u‖`,
///   `e_x = (a − (a·e_y) e_y) / ‖a − (a·e_y) e_y‖`, and `e_z = e_x × e_y`.
///
/// In the paper's row-vector notation `R_ACS` has the rows `e_x, e_y, e_z`, so that
/// `V_local = (V_world − o) R_ACSᵀ` and `V_world = V_local R_ACS + o`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Acs {
    /// Origin, metres.
    pub origin: Point3<f64>,
    /// Rotation whose columns are `e_x, e_y, e_z` (that is `R_ACSᵀ`).
    pub axes: Rotation3<f64>,
}

impl Acs {
    /// The ACS of four joint heads (see the type's documentation).
    pub fn from_joints(
        hip_left: &Point3<f64>,
        hip_right: &Point3<f64>,
        shoulder_left: &Point3<f64>,
        shoulder_right: &Point3<f64>,
    ) -> Result<Self, BodyError> {
        let origin = nalgebra::center(hip_left, hip_right);
        let up = nalgebra::center(shoulder_left, shoulder_right) - origin;
        let lateral = (hip_left - hip_right) + (shoulder_left - shoulder_right);
        let up_norm = up.norm();
        if !up_norm.is_finite() || up_norm <= MIN_CUE_M {
            return Err(BodyError::Acs(format!(
                "shoulders and hips coincide ({up_norm} m)"
            )));
        }
        let e_y = up / up_norm;
        let x = lateral - e_y * lateral.dot(&e_y);
        let x_norm = x.norm();
        if !x_norm.is_finite() || x_norm <= MIN_CUE_M {
            return Err(BodyError::Acs(format!(
                "no lateral cue across the trunk axis ({x_norm} m)"
            )));
        }
        let e_x = x / x_norm;
        let e_z = e_x.cross(&e_y);
        let axes = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[e_x, e_y, e_z]));
        Ok(Acs { origin, axes })
    }

    /// The ACS of a rig, from the heads of [`HIP_LEFT`], [`HIP_RIGHT`], [`SHOULDER_LEFT`] and
    /// [`SHOULDER_RIGHT`]; expressed in the rig's frame.
    pub fn from_rig(rig: &Rig) -> Result<Self, BodyError> {
        let head = |name: &str| {
            rig.joints
                .iter()
                .find(|j| j.name == name)
                .map(|j| Point3::from(j.head))
                .ok_or_else(|| BodyError::Acs(format!("the rig has no joint `{name}`")))
        };
        Acs::from_joints(
            &head(HIP_LEFT)?,
            &head(HIP_RIGHT)?,
            &head(SHOULDER_LEFT)?,
            &head(SHOULDER_RIGHT)?,
        )
    }

    /// `e_x`, `e_y`, `e_z`.
    pub fn axis(&self, i: usize) -> Vector3<f64> {
        self.axes.matrix().column(i).into_owned()
    }

    /// A point of the rig's frame in ACS coordinates: `(p − o) R_ACSᵀ`.
    pub fn to_local(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.axes.inverse() * (p - self.origin))
    }

    /// A point in ACS coordinates back in the rig's frame: `p_local R_ACS + o`.
    pub fn to_parent(&self, p: &Point3<f64>) -> Point3<f64> {
        self.origin + self.axes * p.coords
    }

    /// The map from the rig's frame to ACS coordinates as a joint transform, for example to
    /// express a rest rig in `body`: `shaped.rest_rig(Frame::Body, &acs.local_transform())`.
    pub fn local_transform(&self) -> JointTransform {
        let inverse = UnitQuaternion::from_rotation_matrix(&self.axes.inverse());
        JointTransform::from_rigid_parts(inverse, -(inverse * self.origin.coords))
    }

    /// The ACS as the schema transform `body` in `world` (`p_world = R p_body + t`), for an
    /// ACS built from a rig in `world`.
    pub fn to_transform(&self) -> Transform {
        let q = UnitQuaternion::from_rotation_matrix(&self.axes);
        Transform {
            parent: Frame::World,
            child: Frame::Body,
            translation: self.origin.coords.into(),
            rotation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use same_schemas::Validate;

    #[test]
    fn upright_subject_gives_the_model_axes() {
        let acs = Acs::from_joints(
            &Point3::new(0.1, 0.9, 0.0),
            &Point3::new(-0.1, 0.9, 0.0),
            &Point3::new(0.2, 1.4, 0.02),
            &Point3::new(-0.2, 1.4, 0.02),
        )
        .unwrap();
        assert_eq!(acs.origin, Point3::new(0.0, 0.9, 0.0));
        assert!((acs.axis(0) - Vector3::x()).norm() < 1e-12);
        let e_y = Vector3::new(0.0, 0.5, 0.02).normalize();
        assert!((acs.axis(1) - e_y).norm() < 1e-12);
        assert!((acs.axis(2) - Vector3::x().cross(&e_y)).norm() < 1e-12);
        assert!((acs.axes.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn follows_a_rigid_motion_and_maps_points_both_ways() {
        let r = Rotation3::from_euler_angles(0.3, -1.1, 2.0);
        let t = Vector3::new(1.0, -2.0, 0.5);
        let m = |p: Point3<f64>| r * p + t;
        let pts = [
            Point3::new(0.1, 0.9, 0.0),
            Point3::new(-0.12, 0.91, 0.01),
            Point3::new(0.2, 1.4, 0.03),
            Point3::new(-0.19, 1.38, 0.02),
        ];
        let a = Acs::from_joints(&pts[0], &pts[1], &pts[2], &pts[3]).unwrap();
        let b = Acs::from_joints(&m(pts[0]), &m(pts[1]), &m(pts[2]), &m(pts[3])).unwrap();
        assert!(((r * a.axes).matrix() - b.axes.matrix()).norm() < 1e-12);
        let p = Point3::new(0.3, 1.1, 0.2);
        assert!((a.to_local(&p) - b.to_local(&m(p))).norm() < 1e-12);
        assert!((b.to_parent(&b.to_local(&p)) - p).norm() < 1e-12);
        assert!((b.local_transform().apply(&p) - b.to_local(&p)).norm() < 1e-12);
        let tf = b.to_transform();
        tf.validate().unwrap();
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            tf.rotation.w,
            tf.rotation.x,
            tf.rotation.y,
            tf.rotation.z,
        ));
        let local = Point3::new(0.05, -0.2, 0.1);
        let world = q * local + Vector3::from(tf.translation);
        assert!((world - b.to_parent(&local)).norm() < 1e-12);
    }

    #[test]
    fn degenerate_cues_are_errors() {
        let p = Point3::new(0.0, 1.0, 0.0);
        assert!(Acs::from_joints(&p, &p, &p, &p).is_err());
        let up = Point3::new(0.0, 1.5, 0.0);
        assert!(Acs::from_joints(&p, &p, &up, &up).is_err());
    }
}
