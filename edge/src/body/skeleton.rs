//! Bone rest frames from head, tail and Blender roll.

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};

use super::error::BodyError;

/// `p_blender = C p_makehuman`: Blender is Z-up with the character facing −Y, MakeHuman is
/// Y-up facing +Z (`x_b = x, y_b = −z, z_b = y`).
fn blender_from_makehuman() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
}

/// The rest orientation of a bone: a rotation whose columns are the bone's x, y, z axes in
/// MakeHuman (`body`) axes. The y axis points from head to tail and the roll turns x and z
/// about it, computed as Blender's `vec_roll_to_mat3` does in Blender's frame (the minimal
/// rotation taking Blender's +Y to the bone direction, then the roll about the bone), so
/// that the rig's `roll` values keep their meaning.
pub(crate) fn bone_rotation(
    head: &Vector3<f64>,
    tail: &Vector3<f64>,
    roll: f64,
) -> Result<UnitQuaternion<f64>, BodyError> {
    let c = blender_from_makehuman();
    let d = c * (tail - head);
    let len = d.norm();
    if !len.is_finite() || len <= 1e-9 {
        return Err(BodyError::Rig(format!(
            "bone of length {len} m has no direction"
        )));
    }
    let nor = d / len;
    let (x, y, z) = (nor.x, nor.y, nor.z);
    let theta_alt = x * x + z * z;
    // Blender's `1 + y`, written as `(x² + z²) / (1 − y)` when the bone points down −Y so that
    // it keeps full precision (Blender instead switches to a series below an f32 threshold).
    let theta = if y > -0.5 {
        1.0 + y
    } else {
        theta_alt / (1.0 - y)
    };
    let bend = if theta_alt > 1e-24 || y > 0.0 {
        // Columns: bone x, bone y (= nor), bone z.
        Matrix3::new(
            1.0 - x * x / theta,
            x,
            -x * z / theta,
            -x,
            y,
            -z,
            -x * z / theta,
            z,
            1.0 - z * z / theta,
        )
    } else {
        // The bone points exactly along −Y.
        Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0)
    };
    let rolled = Rotation3::from_axis_angle(&Unit::new_unchecked(nor), roll).into_inner() * bend;
    let in_makehuman = c.transpose() * rolled;
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(in_makehuman));
    Ok(UnitQuaternion::new_normalize(q.into_inner()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bone_y_axis_points_to_the_tail_and_roll_turns_about_it() {
        let head = Vector3::new(0.1, 0.2, 0.3);
        let tail = Vector3::new(0.4, -0.1, 0.5);
        let dir = (tail - head).normalize();
        let r0 = bone_rotation(&head, &tail, 0.0).unwrap();
        let r1 = bone_rotation(&head, &tail, 0.6).unwrap();
        let m0 = r0.to_rotation_matrix();
        let m1 = r1.to_rotation_matrix();
        assert!((m0.matrix().column(1) - dir).norm() < 1e-12);
        assert!((m1.matrix().column(1) - dir).norm() < 1e-12);
        assert!((m0.matrix().determinant() - 1.0).abs() < 1e-12);
        let angle = m0.matrix().column(0).dot(&m1.matrix().column(0)).acos();
        assert!((angle - 0.6).abs() < 1e-9);
    }

    #[test]
    fn unrolled_bone_along_blender_y_is_the_axis_swap() {
        // Blender +Y is MakeHuman −Z: the bone frame is Blender's identity.
        let r = bone_rotation(&Vector3::zeros(), &Vector3::new(0.0, 0.0, -1.0), 0.0).unwrap();
        let expected = blender_from_makehuman().transpose();
        assert!((r.to_rotation_matrix().into_inner() - expected).norm() < 1e-12);
    }

    #[test]
    fn bones_near_minus_blender_y_stay_orthonormal() {
        for tilt in [1e-2, 1e-4, 1e-7] {
            // Blender −Y is MakeHuman +Z.
            let tail = Vector3::new(tilt, 0.3 * tilt, 1.0);
            let m = bone_rotation(&Vector3::zeros(), &tail, 0.2)
                .unwrap()
                .to_rotation_matrix();
            let m = m.into_inner();
            assert!(
                (m.transpose() * m - Matrix3::identity()).norm() < 1e-14,
                "tilt {tilt}"
            );
            assert!((m.column(1) - tail.normalize()).norm() < 1e-14);
        }
    }

    #[test]
    fn bone_pointing_along_minus_blender_y_is_handled() {
        let r = bone_rotation(&Vector3::zeros(), &Vector3::new(0.0, 0.0, 1.0), 0.0).unwrap();
        let m = r.to_rotation_matrix();
        assert!((m.matrix().column(1) - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn zero_length_bone_is_an_error() {
        let p = Vector3::new(1.0, 2.0, 3.0);
        assert!(bone_rotation(&p, &p, 0.0).is_err());
    }
}
