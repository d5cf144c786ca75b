//! The one place that converts between SAMe's math types: nalgebra `f64` (all of SAMe's own
//! geometry), parry3d 0.31's glam `f32` types (its queries), and the `[f64; 3]` /
//! `Quaternion` wire types of `same-schemas`.
//!
//! parry3d is built with `f32`; conversions to it round to the nearest `f32` (about 0.1 µm at
//! 1 m), conversions from it are exact.

use nalgebra::{
    Isometry3, Point3, Quaternion as NaQuaternion, Translation3, UnitQuaternion, Vector3,
};
use parry3d::math::{Pose, Rot3, Vector};
use same_schemas::{Pose as WirePose, Quaternion as WireQuaternion, Vec3};

/// nalgebra vector to parry (glam) vector.
pub fn to_parry(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// nalgebra point to parry (glam) vector; parry 0.31 represents points as vectors.
pub fn point_to_parry(p: &Point3<f64>) -> Vector {
    to_parry(&p.coords)
}

/// parry (glam) vector to nalgebra vector.
pub fn from_parry(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// parry (glam) vector to nalgebra point.
pub fn point_from_parry(v: Vector) -> Point3<f64> {
    Point3::from(from_parry(v))
}

/// nalgebra rotation to parry (glam) rotation.
pub fn rotation_to_parry(q: &UnitQuaternion<f64>) -> Rot3 {
    Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// parry (glam) rotation to nalgebra rotation.
pub fn rotation_from_parry(q: Rot3) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(NaQuaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ))
}

/// nalgebra isometry to parry pose.
pub fn isometry_to_parry(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        to_parry(&iso.translation.vector),
        rotation_to_parry(&iso.rotation),
    )
}

/// parry pose to nalgebra isometry.
pub fn isometry_from_parry(pose: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(from_parry(pose.translation)),
        rotation_from_parry(pose.rotation),
    )
}

/// Wire `[x, y, z]` to nalgebra vector.
pub fn vec_from_wire(v: &Vec3) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// nalgebra vector to wire `[x, y, z]`.
pub fn vec_to_wire(v: &Vector3<f64>) -> Vec3 {
    [v.x, v.y, v.z]
}

/// Wire quaternion `(x, y, z, w)` to a nalgebra unit quaternion (normalised).
pub fn quaternion_from_wire(q: &WireQuaternion) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(NaQuaternion::new(q.w, q.x, q.y, q.z))
}

/// nalgebra unit quaternion to wire `(x, y, z, w)`, with `w >= 0` so that equal rotations
/// have one representation (determinism).
pub fn quaternion_to_wire(q: &UnitQuaternion<f64>) -> WireQuaternion {
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    WireQuaternion {
        x: s * q.i,
        y: s * q.j,
        z: s * q.k,
        w: s * q.w,
    }
}

/// Wire pose to nalgebra isometry.
pub fn pose_from_wire(p: &WirePose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec_from_wire(&p.position)),
        quaternion_from_wire(&p.orientation),
    )
}

/// nalgebra isometry to wire pose.
pub fn pose_to_wire(iso: &Isometry3<f64>) -> WirePose {
    WirePose {
        position: vec_to_wire(&iso.translation.vector),
        orientation: quaternion_to_wire(&iso.rotation),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iso() -> Isometry3<f64> {
        Isometry3::new(Vector3::new(0.1, -0.2, 1.5), Vector3::new(0.3, -0.7, 0.2))
    }

    #[test]
    fn parry_round_trip_is_within_f32_rounding() {
        let a = iso();
        let b = isometry_from_parry(&isometry_to_parry(&a));
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-6);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-6);
        let p = Point3::new(0.25, 0.5, -0.125);
        assert_eq!(
            point_from_parry(point_to_parry(&p)),
            p,
            "dyadic values are exact"
        );
    }

    #[test]
    fn parry_and_nalgebra_rotate_alike() {
        let a = iso();
        let v = Vector3::new(0.3, 0.1, -0.4);
        let by_nalgebra = a.rotation * v;
        let by_parry = from_parry(rotation_to_parry(&a.rotation) * to_parry(&v));
        assert!((by_nalgebra - by_parry).norm() < 1e-6);
    }

    #[test]
    fn wire_round_trip_is_exact_and_canonical() {
        let a = iso();
        let wire = pose_to_wire(&a);
        assert!(wire.orientation.w >= 0.0);
        let b = pose_from_wire(&wire);
        assert!((a.translation.vector - b.translation.vector).norm() == 0.0);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
        let flipped = UnitQuaternion::new_unchecked(-a.rotation.into_inner());
        assert_eq!(quaternion_to_wire(&flipped), wire.orientation);
    }
}
