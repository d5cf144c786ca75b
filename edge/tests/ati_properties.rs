//! Property tests of ATI over random synthetic bodies: randomly scaled, rotated and placed
//! ellipsoid skins with a random internal target. All geometry is synthetic.

mod ati_support;

use ati_support::*;
use nalgebra::{Point3, Vector3};
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;
use proptest::prelude::*;
use same_edge::ati::{Ati, AtiInput, AtiRequest};
use same_edge::convert::{from_parry, quaternion_from_wire, to_parry, vec_from_wire};
use same_schemas::{AnatomyState, OrganKey, SCHEMA_VERSION, TaskType, Validate};

fn body() -> impl Strategy<Value = ([f64; 3], [f64; 3], f64, [f64; 3], [f64; 3], usize)> {
    (
        [0.10..0.25_f64, 0.20..0.40, 0.08..0.18],
        [-1.0..1.0_f64, -1.0..1.0, 0.1..1.0],
        -3.0..3.0_f64,
        [-1.0..1.0_f64, -1.0..1.0, 0.5..2.0],
        [-0.75..0.75_f64, -0.75..0.75, -0.75..0.75],
        0..3_usize,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn candidates_lie_on_the_skin_face_outward_and_point_at_the_target(
        (semi, axis, angle, t, u, organ) in body()
    ) {
        let acs = placement(axis, angle, t);
        let skin = ellipsoid(&acs, semi, 24, 48);
        // A target strictly inside the inscribed polyhedron: within 75% of the semi-axes.
        let local = Vector3::from(u).component_mul(&Vector3::from(semi));
        let local = if local.component_div(&Vector3::from(semi)).norm() > 0.75 {
            local * (0.75 / local.component_div(&Vector3::from(semi)).norm())
        } else {
            local
        };
        let key = ["liver", "kidney_left", "kidney_right"][organ];
        let state = AnatomyState {
            schema_version: SCHEMA_VERSION,
            envelope: envelope(),
            acs: acs_transform(&acs),
            organs: vec![ati_support::organ(&acs, key, local.into(), &[], 0.01, 0.05)],
            bones: Vec::new(),
            synthetic: true,
        };
        let input = AtiInput::from_anatomy(&state, &skin).expect("a valid synthetic body");
        let request = AtiRequest {
            organ: OrganKey::new(key).expect("organ"),
            task: TaskType::Screening,
            rois: vec!["whole".into()],
        };
        let out = Ati::default().initialize(&input, &request, envelope()).expect("ATI");
        prop_assert!(out.validate().is_ok(), "{:?}", out.validate());
        let mesh = TriMesh::new(
            skin.vertices.iter().map(|v| parry3d::math::Vector::from(*v)).collect(),
            skin.triangles.clone(),
        ).expect("mesh");
        let inverse = acs.inverse();
        let target = &out.targets[0];
        prop_assert!(!target.flags.no_access);
        let p_tar = vec_from_wire(&target.p_tar);
        for c in &target.candidates {
            let q = vec_from_wire(&c.contact);
            let gap = (from_parry(mesh.project_local_point(to_parry(&q), false).point) - q).norm();
            prop_assert!(gap < 1e-3, "contact {} m off the skin", gap);
            let n = vec_from_wire(&c.normal);
            prop_assert!((n.norm() - 1.0).abs() < 1e-9);
            // Outward: along the gradient of the ellipsoid's implicit function.
            let ql = inverse * Point3::from(q);
            let grad = acs.rotation * ql.coords.component_div(&Vector3::from(semi).map(|s| s * s));
            prop_assert!(n.dot(&grad) > 0.0, "normal points inward");
            let r = vec_from_wire(&c.ray);
            prop_assert!((r.norm() - 1.0).abs() < 1e-9);
            prop_assert!(((p_tar - q).normalize() - r).norm() < 1e-9, "ray misses the target");
            let quat = quaternion_from_wire(&c.pose.orientation);
            prop_assert!((c.pose.orientation.norm() - 1.0).abs() < 1e-12);
            prop_assert!((quat * Vector3::z()).dot(&(-n)) > 0.0, "the probe axis enters the skin");
            prop_assert!(c.s_align > 0.0 && c.s_skel == 1.0);
        }
    }
}
