//! ATI on synthetic trunks (ellipsoid skins, box ribs): targets, candidates, scores, poses,
//! search regions and typed errors. All geometry is synthetic.

mod ati_support;

use ati_support::*;
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;
use same_edge::ati::{
    Ati, AtiConfig, AtiError, AtiInput, AtiRequest, CameraToRobotBase, SkeletonIndex, SkinIndex,
};
use same_edge::convert::{from_parry, pose_from_wire, to_parry, vec_from_wire};
use same_schemas::{
    AccessRoute, Frame, Mesh, OrganKey, ProbeInitialization, TaskType, Transform, Validate,
    ViewPlane,
};

fn skin(acs: &Isometry3<f64>) -> Mesh {
    ellipsoid(acs, TRUNK, 48, 96)
}

fn request(organ: &str, rois: &[&str]) -> AtiRequest {
    AtiRequest {
        organ: OrganKey::new(organ).expect("organ key"),
        task: TaskType::Localization,
        rois: rois.iter().map(|r| r.to_string()).collect(),
    }
}

fn run(acs: &Isometry3<f64>, with_ribs: bool, req: &AtiRequest) -> ProbeInitialization {
    let bones = if with_ribs { ribs(acs) } else { Vec::new() };
    let input = AtiInput::from_anatomy(&anatomy(acs, bones), &skin(acs)).expect("valid input");
    let out = Ati::default()
        .initialize(&input, req, envelope())
        .expect("ATI succeeds");
    out.validate().expect("the output validates");
    out
}

fn parry_skin(mesh: &Mesh) -> TriMesh {
    TriMesh::new(
        mesh.vertices
            .iter()
            .map(|v| parry3d::math::Vector::from(*v))
            .collect(),
        mesh.triangles.clone(),
    )
    .expect("non-empty")
}

#[test]
fn liver_targets_give_ranked_candidates_on_the_skin_facing_the_target() {
    let acs = placement([0.3, 1.0, -0.2], 0.7, [0.1, -0.4, 1.2]);
    let out = run(
        &acs,
        false,
        &request(
            "liver",
            &["whole", "porta_hepatis", "hepatic_dome", "right_lobe"],
        ),
    );
    assert_eq!(out.targets.len(), 4);
    assert!(out.synthetic);
    let mesh = parry_skin(&skin(&acs));
    let anterior = acs.rotation * Vector3::z();
    for t in &out.targets {
        assert_eq!(t.candidates.len(), 3, "{}", t.location);
        assert!(t.flags.no_skeleton && !t.flags.no_access && !t.flags.fallback_to_centroid);
        let p_tar = vec_from_wire(&t.p_tar);
        for c in &t.candidates {
            let q = vec_from_wire(&c.contact);
            let on_skin = mesh.project_local_point(to_parry(&q), false);
            let gap = (from_parry(on_skin.point) - q).norm();
            assert!(gap < 1e-3, "contact {gap} m off the skin");
            let to_target = (p_tar - q).normalize();
            assert!((to_target - vec_from_wire(&c.ray)).norm() < 1e-9);
            assert!(
                c.s_align > 0.8,
                "anterior access faces the target: {}",
                c.s_align
            );
            assert_eq!(c.s_skel, 1.0);
            assert_eq!(c.access, AccessRoute::Anterior);
            assert!(vec_from_wire(&c.normal).dot(&anterior) > 0.5);
        }
        let region = t.search_region.as_ref().expect("a search region");
        assert_eq!(region.center, t.candidates[0].contact);
    }
}

#[test]
fn rois_resolve_to_landmarks_the_centroid_or_a_flagged_fallback() {
    let acs = Isometry3::identity();
    let out = run(
        &acs,
        false,
        &request("liver", &["porta_hepatis", "centroid", "lateral_x"]),
    );
    let state = &organs(&acs)[0];
    let [porta, centroid, fallback] = &out.targets[..] else {
        panic!("three targets");
    };
    assert_eq!(porta.location.as_str(), "porta_hepatis");
    assert_eq!(porta.p_tar, state.landmarks[0].position);
    assert_eq!(porta.requested, None);
    assert_eq!(centroid.location.as_str(), "whole");
    assert_eq!(centroid.requested.as_deref(), Some("centroid"));
    assert!(!centroid.flags.fallback_to_centroid);
    assert_eq!(centroid.p_tar, state.centroid);
    assert_eq!(fallback.location.as_str(), "whole");
    assert_eq!(fallback.requested.as_deref(), Some("lateral_x"));
    assert!(fallback.flags.fallback_to_centroid);
    assert_eq!(fallback.p_tar, state.centroid);
}

#[test]
fn kidneys_get_side_entries_on_their_own_side() {
    let acs = placement([0.0, 1.0, 0.0], 0.4, [0.0, 0.0, 1.0]);
    for (organ, side) in [("kidney_left", 1.0), ("kidney_right", -1.0)] {
        let out = run(&acs, false, &request(organ, &["whole", "upper_pole"]));
        for t in &out.targets {
            let best = &t.candidates[0];
            assert_ne!(
                best.access,
                AccessRoute::Anterior,
                "a posterior kidney is reached side-on"
            );
            let lateral = (acs.rotation * Vector3::x()) * side;
            assert!(vec_from_wire(&best.normal).dot(&lateral) > 0.0);
            let expected = if t.location.as_str() == "upper_pole" {
                ViewPlane::Intercostal
            } else {
                ViewPlane::Coronal
            };
            assert_eq!(best.view, expected);
        }
    }
}

#[test]
fn poses_put_the_probe_axis_on_the_ray_and_the_marker_toward_the_head() {
    let acs = placement([1.0, 0.0, 0.0], -0.3, [0.0, 0.2, 0.9]);
    let out = run(&acs, false, &request("liver", &["whole"]));
    let head = acs.rotation * Vector3::y();
    for c in &out.targets[0].candidates {
        assert_eq!(c.view, ViewPlane::Sagittal);
        let pose = pose_from_wire(&c.pose);
        assert_eq!(pose.translation.vector, vec_from_wire(&c.contact));
        let axis = pose.rotation * Vector3::z();
        let marker = pose.rotation * Vector3::x();
        let angle = axis.dot(&vec_from_wire(&c.ray)).clamp(-1.0, 1.0).acos();
        assert!(c.tilt_rad <= Ati::default().config().max_tilt_rad() + 1e-9);
        if c.tilt_rad < Ati::default().config().max_tilt_rad() {
            assert!(angle < 1e-9, "untilted: the probe axis is the ray");
        }
        assert!(marker.dot(&axis).abs() < 1e-9);
        assert!(marker.dot(&head) > 0.9, "sagittal marker toward the head");
    }
}

#[test]
fn a_zero_tilt_limit_points_the_probe_along_the_inward_normal() {
    let acs = Isometry3::identity();
    let input = AtiInput::from_anatomy(&anatomy(&acs, Vec::new()), &skin(&acs)).expect("input");
    let ati = Ati::new(AtiConfig::default().with_max_tilt_rad(0.0).expect("valid"));
    let out = ati
        .initialize(&input, &request("liver", &["right_lobe"]), envelope())
        .expect("ATI");
    for c in &out.targets[0].candidates {
        let axis = pose_from_wire(&c.pose).rotation * Vector3::z();
        assert!((axis + vec_from_wire(&c.normal)).norm() < 1e-9);
        assert!(c.tilt_rad < 1e-7);
    }
}

#[test]
fn ribs_in_the_way_lower_s_skel_and_steer_the_ranking() {
    let acs = Isometry3::identity();
    let free = run(&acs, false, &request("liver", &["hepatic_dome"]));
    let blocked = run(&acs, true, &request("liver", &["hepatic_dome"]));
    let (free, blocked) = (&free.targets[0], &blocked.targets[0]);
    assert!(free.flags.no_skeleton && !blocked.flags.no_skeleton);
    assert!(free.candidates.iter().all(|c| c.s_skel == 1.0));
    // The rib-free optimum passes within delta_skel of a rib ...
    let delta = Ati::default().config().delta_skel_m();
    let skeleton = SkeletonIndex::new(&ribs(&acs))
        .expect("bones")
        .expect("a skeleton");
    let p_tar = Point3::from(vec_from_wire(&free.p_tar));
    let q_free = Point3::from(vec_from_wire(&free.candidates[0].contact));
    let d_free = skeleton.clearance_m(&q_free, &p_tar, delta);
    assert!(
        d_free < delta,
        "the straight path grazes a rib ({d_free} m)"
    );
    // ... so with the skeleton another contact wins, scoring above the penalised optimum.
    let best = &blocked.candidates[0];
    assert_ne!(best.contact, free.candidates[0].contact);
    assert!(best.score > free.candidates[0].s_align * d_free / delta);
    for c in &blocked.candidates {
        assert!((c.score - c.s_align * c.s_skel).abs() < 1e-12);
    }
}

#[test]
fn the_search_region_is_the_95_percent_ellipse_of_sigma_pos_at_the_centroid() {
    let acs = placement([0.2, 0.5, 1.0], 1.1, [0.3, 0.0, 1.0]);
    let out = run(&acs, false, &request("liver", &["whole", "hepatic_dome"]));
    let sigma = 0.01;
    let expected = (5.991_464_547_107_979_f64).sqrt() * sigma;
    let centroid = out.targets[0].search_region.as_ref().expect("region");
    for a in centroid.semi_axes_m {
        assert!((a - expected).abs() < 1e-9, "{a} vs {expected}");
    }
    assert_eq!(centroid.confidence, 0.95);
    let n = vec_from_wire(&centroid.normal);
    assert!(vec_from_wire(&centroid.major_axis).dot(&n).abs() < 1e-9);
    // Off the centroid, the log-scale uncertainty adds to sigma_pos.
    let dome = out.targets[1].search_region.as_ref().expect("region");
    assert!(dome.semi_axes_m[0] > expected + 1e-4);
    assert!(dome.semi_axes_m[0] >= dome.semi_axes_m[1]);
}

#[test]
fn robot_base_poses_follow_the_extrinsic() {
    let acs = Isometry3::identity();
    let t = placement([0.0, 0.0, 1.0], 0.5, [1.0, 2.0, 0.5]);
    let extrinsic = Transform {
        parent: Frame::RobotBase,
        child: Frame::Camera,
        ..acs_transform(&t)
    };
    let input = AtiInput::from_anatomy(&anatomy(&acs, Vec::new()), &skin(&acs))
        .expect("input")
        .with_robot_base(CameraToRobotBase::from_transform(&extrinsic).expect("extrinsic"));
    let out = Ati::default()
        .initialize(&input, &request("liver", &["whole"]), envelope())
        .expect("ATI");
    for c in &out.targets[0].candidates {
        let world = pose_from_wire(&c.pose);
        let base = pose_from_wire(c.pose_robot_base.as_ref().expect("robot_base pose"));
        let want = t * world;
        assert!((base.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!(base.rotation.angle_to(&want.rotation) < 1e-9);
    }
    let wrong = Transform {
        parent: Frame::World,
        ..extrinsic
    };
    assert!(matches!(
        CameraToRobotBase::from_transform(&wrong),
        Err(AtiError::Extrinsic(_))
    ));
}

#[test]
fn the_same_inputs_give_bit_identical_outputs() {
    let acs = placement([0.1, 0.9, 0.3], 2.0, [0.0, 0.5, 1.5]);
    let req = request("kidney_right", &["whole", "lower_pole", "renal_hilum"]);
    // The content, not the envelope (which carries a fresh message id and time).
    let a = serde_json::to_string(&run(&acs, true, &req).targets).expect("json");
    let b = serde_json::to_string(&run(&acs, true, &req).targets).expect("json");
    assert_eq!(a, b);
}

#[test]
fn a_target_outside_the_skin_is_a_typed_error() {
    let acs = Isometry3::identity();
    let mut state = anatomy(&acs, Vec::new());
    state.organs[0].centroid = [0.5, 0.0, 0.0];
    let input = AtiInput::from_anatomy(&state, &skin(&acs)).expect("input");
    let err = Ati::default()
        .initialize(&input, &request("liver", &["whole"]), envelope())
        .expect_err("outside");
    assert!(matches!(err, AtiError::TargetOutsideBody { .. }), "{err}");
}

#[test]
fn requests_without_the_organ_or_rois_are_typed_errors() {
    let acs = Isometry3::identity();
    let input = AtiInput::from_anatomy(&anatomy(&acs, Vec::new()), &skin(&acs)).expect("input");
    let ati = Ati::default();
    assert!(matches!(
        ati.initialize(&input, &request("spleen", &["whole"]), envelope()),
        Err(AtiError::MissingOrgan(_))
    ));
    assert!(matches!(
        ati.initialize(&input, &request("liver", &[]), envelope()),
        Err(AtiError::RoiCount { count: 0, .. })
    ));
    let long = "x".repeat(200);
    assert!(matches!(
        ati.initialize(&input, &request("liver", &[&long]), envelope()),
        Err(AtiError::RoiTooLong { .. })
    ));
}

#[test]
fn bad_skins_are_rejected_with_their_reason() {
    let good = skin(&Isometry3::identity());
    assert!(SkinIndex::new(&good).is_ok());

    let mut inverted = good.clone();
    inverted.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    assert!(matches!(
        SkinIndex::new(&inverted),
        Err(AtiError::InvertedSkin { .. })
    ));

    let mut open = good.clone();
    open.triangles.pop();
    assert!(matches!(
        SkinIndex::new(&open),
        Err(AtiError::OpenSkin { boundary_edges: 3 })
    ));

    let mut doubled = good.clone();
    doubled.triangles.push(good.triangles[0]);
    assert!(matches!(
        SkinIndex::new(&doubled),
        Err(AtiError::NonManifoldSkin { .. })
    ));

    let mut nan = good.clone();
    nan.vertices[5][1] = f32::NAN;
    assert!(matches!(SkinIndex::new(&nan), Err(AtiError::SkinSchema(_))));

    let mut camera = good.clone();
    camera.frame = Frame::Camera;
    assert!(matches!(
        SkinIndex::new(&camera),
        Err(AtiError::SkinSchema(_))
    ));

    let mut collapsed = good.clone();
    let [a, b, _] = collapsed.triangles[200];
    collapsed.vertices[b as usize] = collapsed.vertices[a as usize];
    assert!(matches!(
        SkinIndex::new(&collapsed),
        Err(AtiError::DegenerateSkinTriangle { .. })
    ));
}

#[test]
fn bad_organs_and_configs_are_typed_errors() {
    let acs = Isometry3::identity();
    let mut state = anatomy(&acs, Vec::new());
    state.organs[1].sigma2_pos[2] = f64::NAN;
    assert!(matches!(
        AtiInput::from_anatomy(&state, &skin(&acs)),
        Err(AtiError::OrganSchema { .. })
    ));
    assert!(AtiConfig::default().with_k_cand(0).is_err());
    assert!(AtiConfig::default().with_delta_skel_m(f64::NAN).is_err());
    assert!(AtiConfig::default().with_max_tilt_rad(2.0).is_err());
    assert!(AtiConfig::default().with_candidate_radius_m(-1.0).is_err());
}

#[test]
fn the_ray_of_each_candidate_meets_the_target_through_the_body() {
    // A point inside the trunk: p_tar + t r never leaves the skin before reaching p_tar.
    let acs = Isometry3::identity();
    let input = AtiInput::from_anatomy(&anatomy(&acs, Vec::new()), &skin(&acs)).expect("input");
    let out = Ati::default()
        .initialize(&input, &request("kidney_left", &["whole"]), envelope())
        .expect("ATI");
    let t = &out.targets[0];
    for c in &t.candidates {
        let q = Point3::from(vec_from_wire(&c.contact));
        let mid = q + (vec_from_wire(&t.p_tar) - q.coords) * 0.5;
        assert!(input.skin().contains(&Point3::from(mid.coords)));
    }
}

#[test]
fn a_ray_that_never_meets_the_skin_gives_no_seed_and_no_candidate() {
    use same_edge::ati::candidates::candidate_set;
    use same_edge::ati::seed::seeds;
    use same_edge::ati::views::access_axes;
    let acs = Isometry3::identity();
    let index = SkinIndex::new(&skin(&acs)).expect("skin");
    // From outside the trunk, pointing away from it: the ray never meets the skin.
    let outside = Point3::new(0.0, 0.0, 0.5);
    let away = nalgebra::Unit::new_normalize(Vector3::z());
    assert!(index.first_hit(&outside, &away).is_none());
    let body = same_edge::body::Acs {
        origin: Point3::origin(),
        axes: nalgebra::Rotation3::identity(),
    };
    let axes = access_axes(OrganKey::new("liver").expect("organ"), &body);
    let none = seeds(&index, &outside, &axes);
    assert!(none.is_empty(), "{none:?}");
    assert!(candidate_set(&index, &outside, &none, &AtiConfig::default()).is_empty());
    // From inside, a bound shorter than the skin's distance finds nothing; a longer one the
    // same hit as the unbounded ray.
    let inside = Point3::origin();
    let hit = index.first_hit(&inside, &away).expect("a hit from inside");
    assert!(
        (hit.distance_m - TRUNK[2]).abs() < 2e-3,
        "{}",
        hit.distance_m
    );
    assert!(
        index
            .first_hit_within(&inside, &away, hit.distance_m - 1e-3)
            .is_none()
    );
    assert_eq!(
        index.first_hit_within(&inside, &away, hit.distance_m + 1e-3),
        Some(hit)
    );
}

#[test]
fn skeletal_clearance_equals_parrys_segment_mesh_distance() {
    use parry3d::math::Pose;
    use parry3d::query;
    use parry3d::shape::Segment;
    let acs = Isometry3::identity();
    let bones = ribs(&acs);
    let index = SkeletonIndex::new(&bones)
        .expect("bones")
        .expect("a skeleton");
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for b in &bones {
        let offset = vertices.len() as u32;
        vertices.extend(
            b.mesh
                .vertices
                .iter()
                .map(|v| parry3d::math::Vector::from(*v)),
        );
        triangles.extend(b.mesh.triangles.iter().map(|t| t.map(|k| k + offset)));
    }
    let mesh = TriMesh::new(vertices, triangles).expect("mesh");
    let target = Point3::new(-0.06, 0.12, 0.0);
    let mut blocked = 0;
    for i in 0..200 {
        // Entry points over the anterior trunk around the ribs.
        let (u, v) = ((i % 20) as f64 / 19.0 - 0.5, (i / 20) as f64 / 9.0 - 0.5);
        let q = Point3::new(0.3 * u, 0.12 + 0.3 * v, TRUNK[2]);
        for cap in [0.01, 0.05] {
            let ours = index.clearance_m(&q, &target, cap);
            let segment = Segment::new(
                parry3d::math::Vector::new(q.x as f32, q.y as f32, q.z as f32),
                parry3d::math::Vector::new(target.x as f32, target.y as f32, target.z as f32),
            );
            let theirs = query::distance(&Pose::IDENTITY, &segment, &Pose::IDENTITY, &mesh)
                .expect("supported");
            let want = f64::from(theirs.distance).min(cap);
            assert!((ours - want).abs() < 1e-5, "{q}: {ours} vs {want}");
            blocked += usize::from(ours < cap);
        }
    }
    assert!(blocked > 20, "the ribs block some paths: {blocked}");
}
