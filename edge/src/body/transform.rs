//! Per-joint similarity transforms in the paper's row-vector convention.

use nalgebra::{Matrix3, Matrix4, Point3, UnitQuaternion, Vector3};

use super::error::BodyError;

/// A joint transform `G = [[(s R)^T, 0], [t^T, 1]]` acting from the right on augmented row
/// vectors, `[v' 1] = [v 1] G`, that is `v' = s R v + t` (Supplementary Methods, "Canonical
/// parametric-body space"). `R` is a rotation, `t` a translation in metres and `s > 0` a
/// uniform scale (1 for the MakeHuman rig; kept so that the same transforms serve
/// canonicalization and synthesis).
///
/// Row-vector products compose left to right: `a.then(&b)` is `G_a G_b`, which applies `a`
/// first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTransform {
    rotation: UnitQuaternion<f64>,
    translation: Vector3<f64>,
    scale: f64,
}

impl JointTransform {
    /// The identity transform.
    pub fn identity() -> Self {
        JointTransform {
            rotation: UnitQuaternion::identity(),
            translation: Vector3::zeros(),
            scale: 1.0,
        }
    }

    /// A transform from its parts; the translation must be finite and the scale finite and
    /// positive.
    pub fn new(
        rotation: UnitQuaternion<f64>,
        translation: Vector3<f64>,
        scale: f64,
    ) -> Result<Self, BodyError> {
        if !translation.iter().all(|c| c.is_finite()) {
            return Err(BodyError::Transform(format!(
                "translation {translation:?} is not finite"
            )));
        }
        if !rotation.coords.iter().all(|c| c.is_finite()) {
            return Err(BodyError::Transform("rotation is not finite".into()));
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(BodyError::Transform(format!(
                "scale {scale} must be finite and > 0"
            )));
        }
        Ok(JointTransform {
            rotation,
            translation,
            scale,
        })
    }

    /// A rigid transform (`s = 1`).
    pub fn rigid(
        rotation: UnitQuaternion<f64>,
        translation: Vector3<f64>,
    ) -> Result<Self, BodyError> {
        Self::new(rotation, translation, 1.0)
    }

    /// A rigid transform from parts that are finite by construction (a unit quaternion and the
    /// translation of finite points).
    pub(crate) fn from_rigid_parts(
        rotation: UnitQuaternion<f64>,
        translation: Vector3<f64>,
    ) -> Self {
        JointTransform {
            rotation,
            translation,
            scale: 1.0,
        }
    }

    /// The rotation `R`.
    pub fn rotation(&self) -> &UnitQuaternion<f64> {
        &self.rotation
    }

    /// The translation `t`, metres.
    pub fn translation(&self) -> &Vector3<f64> {
        &self.translation
    }

    /// The uniform scale `s`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The 4x4 matrix `G` of the row-vector convention.
    pub fn row_matrix(&self) -> Matrix4<f64> {
        let linear = self.linear().transpose();
        let mut g = Matrix4::identity();
        g.fixed_view_mut::<3, 3>(0, 0).copy_from(&linear);
        g.fixed_view_mut::<1, 3>(3, 0)
            .copy_from(&self.translation.transpose());
        g
    }

    /// `s R` as a column-convention matrix.
    pub(crate) fn linear(&self) -> Matrix3<f64> {
        self.rotation.to_rotation_matrix().into_inner() * self.scale
    }

    /// The row-vector product `G_self G_next`: `self` first, then `next`.
    pub fn then(&self, next: &JointTransform) -> JointTransform {
        JointTransform {
            rotation: next.rotation * self.rotation,
            translation: next.rotation * self.translation * next.scale + next.translation,
            scale: next.scale * self.scale,
        }
    }

    /// `G^{-1}`.
    pub fn inverse(&self) -> JointTransform {
        let inv = self.rotation.inverse();
        JointTransform {
            rotation: inv,
            translation: -(inv * self.translation) / self.scale,
            scale: 1.0 / self.scale,
        }
    }

    /// `[p 1] G`.
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation * p.coords * self.scale + self.translation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{RowVector4, Vector4};

    fn sample(a: f64, t: [f64; 3], s: f64) -> JointTransform {
        let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8));
        JointTransform::new(
            UnitQuaternion::from_axis_angle(&axis, a),
            Vector3::from(t),
            s,
        )
        .unwrap()
    }

    #[test]
    fn apply_matches_the_row_matrix() {
        let g = sample(0.7, [0.1, -0.2, 0.3], 1.3);
        let p = Point3::new(0.4, 0.5, -0.6);
        let row = RowVector4::new(p.x, p.y, p.z, 1.0) * g.row_matrix();
        let q = g.apply(&p);
        assert!((row - RowVector4::new(q.x, q.y, q.z, 1.0)).norm() < 1e-12);
        assert_eq!(g.row_matrix().column(3), Vector4::new(0.0, 0.0, 0.0, 1.0));
    }

    #[test]
    fn then_is_the_row_product_and_inverse_undoes() {
        let a = sample(0.7, [0.1, -0.2, 0.3], 1.3);
        let b = sample(-1.2, [1.0, 2.0, -0.5], 0.8);
        assert!((a.then(&b).row_matrix() - a.row_matrix() * b.row_matrix()).norm() < 1e-12);
        let id = a.then(&a.inverse()).row_matrix();
        assert!((id - Matrix4::identity()).norm() < 1e-12);
    }

    #[test]
    fn rejects_bad_scale_and_translation() {
        let r = UnitQuaternion::identity();
        assert!(JointTransform::new(r, Vector3::zeros(), 0.0).is_err());
        assert!(JointTransform::new(r, Vector3::zeros(), f64::NAN).is_err());
        assert!(JointTransform::new(r, Vector3::new(f64::INFINITY, 0.0, 0.0), 1.0).is_err());
    }
}
