//! Fits to synthetic bodies (all figures here are synthetic): a body of known macros and
//! pose, its skin displaced by per-vertex noise, keypoints taken from surface landmarks of
//! that skin (centroids of skin patches, not the model's joints).

use std::path::Path;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use same_schemas::{DepthStatus, Frame, KeypointName, Validate};

use super::*;
use crate::body::{BodyModel, JointTransform, Pose};
use crate::mesh_io::{self, MeshError};

fn model() -> BodyModel {
    BodyModel::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/body_model_v1.bin"))
        .unwrap()
}

/// splitmix64: a deterministic uniform stream in `[-1, 1)`.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

const LIMB_KEYPOINTS: [(KeypointName, &str); 12] = [
    (KeypointName::LeftShoulder, "upperarm01.L"),
    (KeypointName::RightShoulder, "upperarm01.R"),
    (KeypointName::LeftElbow, "lowerarm01.L"),
    (KeypointName::RightElbow, "lowerarm01.R"),
    (KeypointName::LeftWrist, "wrist.L"),
    (KeypointName::RightWrist, "wrist.R"),
    (KeypointName::LeftHip, "upperleg01.L"),
    (KeypointName::RightHip, "upperleg01.R"),
    (KeypointName::LeftKnee, "lowerleg01.L"),
    (KeypointName::RightKnee, "lowerleg01.R"),
    (KeypointName::LeftAnkle, "foot.L"),
    (KeypointName::RightAnkle, "foot.R"),
];

const TRUNK_JOINTS: [&str; 13] = [
    "root",
    "spine05",
    "spine04",
    "spine03",
    "spine02",
    "spine01",
    "neck01",
    "upperleg01.L",
    "upperleg01.R",
    "clavicle.L",
    "clavicle.R",
    "upperarm01.L",
    "upperarm01.R",
];

/// A synthetic subject: observed skin, keypoints and the true joint heads in `world`.
struct Subject {
    skin: mesh_io::TriMesh,
    keypoints: Vec<Keypoint3d>,
    truth_heads: Vec<Point3<f64>>,
    truth_macros: MacroParameters,
}

fn subject(model: &BodyModel, skin_noise_m: f64, keypoint_noise_m: f64, seed: u64) -> Subject {
    let truth_macros = MacroParameters {
        gender: 0.8,
        age: 0.5,
        muscle: 0.5,
        weight: 0.62,
        height: 0.66,
        proportions: 0.5,
    };
    let shaped = model.shape(&truth_macros).unwrap();
    // Supine on a bed, turned a little, lifted to bed height.
    let rotation = UnitQuaternion::from_scaled_axis(Vector3::z() * 0.3)
        * UnitQuaternion::from_scaled_axis(Vector3::x() * -std::f64::consts::FRAC_PI_2);
    let placement = JointTransform::rigid(rotation, Vector3::new(0.2, -0.1, 0.9)).unwrap();
    let mut pose = Pose::rest(model.joint_count(), placement);
    for (name, w) in [
        ("spine03", [0.05, 0.08, -0.04]),
        ("neck01", [0.1, 0.0, 0.05]),
        ("upperarm01.L", [0.15, 0.1, 0.2]),
        ("upperarm01.R", [-0.1, 0.0, -0.15]),
        ("lowerarm01.L", [0.3, 0.0, 0.0]),
        ("lowerarm01.R", [0.2, 0.0, 0.0]),
        ("upperleg01.L", [0.1, 0.0, 0.05]),
        ("upperleg01.R", [-0.08, 0.04, 0.0]),
        ("lowerleg01.L", [0.15, 0.0, 0.0]),
        ("lowerleg01.R", [0.1, 0.0, 0.0]),
    ] {
        let j = model.joint_index(name).unwrap();
        pose.rotations[j] = UnitQuaternion::from_scaled_axis(Vector3::from(w));
    }
    let posed = shaped.pose(&pose).unwrap();
    let triangles = model.skin_triangles();
    let normals = mesh_io::vertex_normals(posed.skin(), triangles);
    let mut noise = Noise(seed);
    let noisy: Vec<Point3<f64>> = posed
        .skin()
        .iter()
        .zip(&normals)
        .map(|(p, n)| p + n * (skin_noise_m * noise.next()))
        .collect();
    let skin = mesh_io::TriMesh::new("synthetic skin", &noisy, triangles).unwrap();
    // Surface landmarks: the skin patch nearest each joint at rest (within 15 mm of the
    // nearest skin distance), followed on the noisy posed skin.
    let keypoints = LIMB_KEYPOINTS
        .iter()
        .map(|(name, bone)| {
            let head = shaped.rest_joints()[model.joint_index(bone).unwrap()].head;
            let d = |p: &Point3<f64>| (p - head).norm();
            let nearest = shaped.skin().iter().map(d).fold(f64::INFINITY, f64::min);
            let patch: Vec<usize> = (0..shaped.skin().len())
                .filter(|&i| d(&shaped.skin()[i]) < nearest + 0.015)
                .collect();
            let centroid =
                patch.iter().map(|&i| noisy[i].coords).sum::<Vector3<f64>>() / patch.len() as f64;
            let jitter = Vector3::new(noise.next(), noise.next(), noise.next()) * keypoint_noise_m;
            Keypoint3d {
                name: *name,
                position: (centroid + jitter).into(),
                confidence: 0.9,
                depth: DepthStatus::Geometric,
            }
        })
        .collect();
    let truth_heads = posed
        .joint_transforms()
        .iter()
        .map(|g| Point3::from(*g.translation()))
        .collect();
    Subject {
        skin,
        keypoints,
        truth_heads,
        truth_macros,
    }
}

fn quick_options() -> FitOptions {
    FitOptions {
        model_stride: 16,
        skin_samples: 900,
        keypoint_rounds: 2,
        keypoint_iterations: 10,
        surface_rounds: 6,
        surface_iterations: 5,
        ..FitOptions::default()
    }
}

/// Median and maximum trunk-joint error, metres.
fn trunk_error(model: &BodyModel, fitted: &FittedBody<'_>, truth: &[Point3<f64>]) -> (f64, f64) {
    let heads = fitted.joint_heads().unwrap();
    let errors: Vec<f64> = TRUNK_JOINTS
        .iter()
        .map(|n| {
            let j = model.joint_index(n).unwrap();
            (heads[j] - truth[j]).norm()
        })
        .collect();
    (
        same_schemas::stats::median(errors.iter().copied()).unwrap(),
        errors.iter().copied().fold(0.0, f64::max),
    )
}

fn report(label: &str, model: &BodyModel, fitted: &FittedBody<'_>, s: &Subject) -> f64 {
    let (median, max) = trunk_error(model, fitted, &s.truth_heads);
    let m = fitted.macros();
    let q = fitted.quality();
    eprintln!(
        "synthetic {label}: trunk-joint error median {:.1} mm, max {:.1} mm; \
         gender {:.3} (true {:.3}), weight {:.3} ({:.3}), height {:.3} ({:.3}); \
         keypoint rmse {:?} m, skin rmse {:?} m, {} iterations",
        median * 1e3,
        max * 1e3,
        m.gender,
        s.truth_macros.gender,
        m.weight,
        s.truth_macros.weight,
        m.height,
        s.truth_macros.height,
        q.keypoint_rmse_m,
        q.skin_rmse_m,
        q.iterations,
    );
    median
}

#[test]
fn clean_keypoints_and_skin_recover_the_trunk_joints() {
    let model = model();
    let s = subject(&model, 0.003, 0.0, 1);
    let fitted = fit(&model, &s.keypoints, Some(&s.skin), &quick_options()).unwrap();
    let median = report("clean", &model, &fitted, &s);
    assert!(median < 0.010, "median trunk-joint error {median} m");
}

#[test]
fn noisy_keypoints_and_skin_stay_within_25_mm() {
    let model = model();
    let s = subject(&model, 0.003, 0.010, 2);
    let fitted = fit(&model, &s.keypoints, Some(&s.skin), &quick_options()).unwrap();
    let median = report("10 mm keypoint noise", &model, &fitted, &s);
    assert!(median < 0.025, "median trunk-joint error {median} m");
}

#[test]
fn keypoints_alone_place_the_body_and_outputs_are_valid_and_deterministic() {
    let model = model();
    let s = subject(&model, 0.003, 0.0, 3);
    let a = fit_keypoints(&model, &s.keypoints, &quick_options()).unwrap();
    let median = report("keypoints only", &model, &a, &s);
    assert!(median < 0.05, "median trunk-joint error {median} m");
    let b = fit_keypoints(&model, &s.keypoints, &quick_options()).unwrap();
    assert_eq!(a.macros(), b.macros());
    assert_eq!(a.pose(), b.pose());

    let rest = a.rest_rig();
    assert_eq!(rest.frame, Frame::Body);
    rest.validate().unwrap();
    let posed = a.posed_rig().unwrap();
    assert_eq!(posed.frame, Frame::World);
    posed.validate().unwrap();
    let skin = a.skin().unwrap();
    skin.validate().unwrap();
    let mesh = mesh_io::TriMesh::from_schema("fitted", &skin).unwrap();
    assert!(
        mesh.signed_volume() > 0.05,
        "volume {}",
        mesh.signed_volume()
    );
    a.acs().unwrap().validate().unwrap();
    a.quality().validate().unwrap();
    assert!(a.quality().keypoint_rmse_m.is_some() && a.quality().skin_rmse_m.is_none());
}

fn keypoint(name: KeypointName, position: [f64; 3], confidence: f64) -> Keypoint3d {
    Keypoint3d {
        name,
        position,
        confidence,
        depth: DepthStatus::Measured,
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let model = model();
    let options = FitOptions::default();
    let s = subject(&model, 0.0, 0.0, 4);
    let mut nan = s.keypoints.clone();
    nan[3].position[1] = f64::NAN;
    assert!(matches!(
        fit_keypoints(&model, &nan, &options),
        Err(FitError::NonFiniteKeypoint {
            field: "position",
            ..
        })
    ));
    let mut over = s.keypoints.clone();
    over[0].confidence = 1.5;
    assert!(matches!(
        fit_keypoints(&model, &over, &options),
        Err(FitError::BadConfidence { .. })
    ));
    assert!(matches!(
        fit_keypoints(&model, &s.keypoints[..4], &options),
        Err(FitError::TooFewKeypoints {
            usable: 4,
            needed: 6
        })
    ));
    let faint: Vec<Keypoint3d> = s
        .keypoints
        .iter()
        .map(|k| Keypoint3d {
            confidence: 0.1,
            ..k.clone()
        })
        .collect();
    assert!(matches!(
        fit_keypoints(&model, &faint, &options),
        Err(FitError::TooFewKeypoints { usable: 0, .. })
    ));
    let collinear: Vec<Keypoint3d> = LIMB_KEYPOINTS
        .iter()
        .enumerate()
        .map(|(i, (n, _))| keypoint(*n, [0.0, 0.1 * i as f64, 0.0], 1.0))
        .collect();
    assert!(matches!(
        fit_keypoints(&model, &collinear, &options),
        Err(FitError::DegenerateKeypoints(_))
    ));
    let millimetres: Vec<Point3<f64>> = s.skin.vertices().iter().map(|p| p * 1000.0).collect();
    let big = mesh_io::TriMesh::new("mm skin", &millimetres, s.skin.triangles()).unwrap();
    assert!(matches!(
        fit_skin(&model, &big, &options),
        Err(FitError::Skin(MeshError::WronglyScaled { .. }))
    ));
    let bad_options = FitOptions {
        joints: vec!["tail".into()],
        ..FitOptions::default()
    };
    assert!(matches!(
        fit_keypoints(&model, &s.keypoints, &bad_options),
        Err(FitError::Options(_))
    ));
}

#[test]
fn hubmap_male_skin_without_keypoints() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/anatomy/hubmap_vh_male/VH_M_Skin.glb");
    if same_schemas::local::require(&path, same_schemas::local::SHARED).is_none() {
        return;
    }
    let model = model();
    let skin = mesh_io::read_skin(&path, mesh_io::Units::M).unwrap();
    let fitted = fit_skin(&model, &skin, &quick_options()).unwrap();
    let heads = fitted.joint_heads().unwrap();
    let hip = |n: &str| heads[model.joint_index(n).unwrap()];
    let q = fitted.quality();
    eprintln!(
        "HuBMAP VH male skin: hips L {:?} R {:?} m, macros {:?}, skin rmse {:?} m",
        hip("upperleg01.L"),
        hip("upperleg01.R"),
        fitted.macros(),
        q.skin_rmse_m
    );
    assert!(q.skin_rmse_m.is_some_and(|r| r < 0.03), "{q:?}");
}

/// A synthetic body (macros and placement of its own) cut to an abdominal slab, from 10 cm
/// below the hips to 32 cm above them (an abdominal CT's field of view), closed by flat caps.
struct SlabSubject {
    skin: mesh_io::TriMesh,
    truth_heads: Vec<Point3<f64>>,
    lo: f64,
    hi: f64,
    /// Where the femoral heads would be: 15 mm below and 35 mm in front of the rig's
    /// mid-hip (the offsets measured on the ICRP phantoms, docs/cohort.md).
    femoral_mid: Point3<f64>,
}

fn slab_subject(model: &BodyModel) -> SlabSubject {
    let macros = MacroParameters {
        gender: 0.7,
        age: 0.5,
        muscle: 0.55,
        weight: 0.6,
        height: 0.6,
        proportions: 0.5,
    };
    let shaped = model.shape(&macros).unwrap();
    let placement =
        JointTransform::rigid(UnitQuaternion::identity(), Vector3::new(0.05, -0.2, 0.1)).unwrap();
    let posed = shaped
        .pose(&Pose::rest(model.joint_count(), placement))
        .unwrap();
    let truth_heads: Vec<Point3<f64>> = posed
        .joint_transforms()
        .iter()
        .map(|g| Point3::from(*g.translation()))
        .collect();
    let hip = |n: &str| truth_heads[model.joint_index(n).unwrap()];
    let mid = nalgebra::center(&hip("upperleg01.L"), &hip("upperleg01.R"));
    let (lo, hi) = (mid.y - 0.10, mid.y + 0.32);
    let (vertices, triangles) =
        field_of_view::test_support::slab_skin(posed.skin(), model.skin_triangles(), lo, hi, 0.03);
    SlabSubject {
        skin: mesh_io::TriMesh::new("synthetic slab skin", &vertices, &triangles).unwrap(),
        truth_heads,
        lo,
        hi,
        femoral_mid: mid + Vector3::new(0.0, -0.015, 0.035),
    }
}

fn slab_options(s: &SlabSubject) -> FitOptions {
    FitOptions {
        initial_orientation: InitialOrientation::Given(UnitQuaternion::identity()),
        field_of_view: Some(
            FieldOfView::slab(Vector3::y(), s.lo, s.hi, 0.01, s.femoral_mid).unwrap(),
        ),
        ..quick_options()
    }
}

#[test]
fn the_cap_filter_drops_the_caps_and_keeps_the_skin() {
    let model = model();
    let s = slab_subject(&model);
    let options = slab_options(&s);
    let fov = options.field_of_view.clone().unwrap();
    let on_caps = |samples: &[u32]| {
        samples
            .iter()
            .filter(|&&v| !fov.interior(&s.skin.vertices()[v as usize]))
            .count()
    };
    let whole = observed_skin(&s.skin, &quick_options()).unwrap();
    assert!(
        on_caps(&whole.samples) > 0,
        "the caps are sampled without a field of view"
    );
    let cut = observed_skin(&s.skin, &options).unwrap();
    assert_eq!(on_caps(&cut.samples), 0);
    assert!(
        cut.samples.len() > options.skin_samples / 2,
        "{}",
        cut.samples.len()
    );
    // The cap centres (on the planes) are gone; skin 2 cm inside the slab stays.
    let deep = cut
        .samples
        .iter()
        .filter(|&&v| fov.depth(&s.skin.vertices()[v as usize]) > 0.02)
        .count();
    assert!(
        deep > cut.samples.len() * 9 / 10,
        "{deep} of {}",
        cut.samples.len()
    );
}

#[test]
fn a_field_of_view_fit_recovers_the_joints_inside_an_abdominal_slab() {
    let model = model();
    let s = slab_subject(&model);
    let options = slab_options(&s);
    let fitted = fit_skin(&model, &s.skin, &options).unwrap();
    let heads = fitted.joint_heads().unwrap();
    let mut inside = Vec::new();
    let mut outside = Vec::new();
    for name in TRUNK_JOINTS {
        let j = model.joint_index(name).unwrap();
        let truth = s.truth_heads[j];
        let d = (heads[j] - truth).norm();
        if truth.y > s.lo + 0.02 && truth.y < s.hi - 0.02 {
            inside.push((name, d));
        } else {
            outside.push((name, d));
        }
    }
    let q = fitted.quality();
    eprintln!(
        "synthetic abdominal slab ({:.2}-{:.2} m): joints inside {:?} mm; outside \
         (extrapolated) {:?} mm; macros {:?}; skin rmse {:?} m",
        s.lo,
        s.hi,
        inside
            .iter()
            .map(|(n, d)| (*n, (d * 1e3).round()))
            .collect::<Vec<_>>(),
        outside
            .iter()
            .map(|(n, d)| (*n, (d * 1e3).round()))
            .collect::<Vec<_>>(),
        fitted.macros(),
        q.skin_rmse_m
    );
    assert!(inside.len() >= 4, "{inside:?}");
    for (name, d) in &inside {
        assert!(*d < 0.02, "{name}: {d} m from the truth");
    }
    assert!(q.skin_rmse_m.is_some_and(|r| r < 0.005), "{q:?}");
    // Deterministic.
    let again = fit_skin(&model, &s.skin, &options).unwrap();
    assert_eq!(fitted.macros(), again.macros());
    assert_eq!(fitted.pose(), again.pose());
    // Principal axes of a slab are no start: the orientation must be given.
    let unoriented = FitOptions {
        initial_orientation: InitialOrientation::PrincipalAxes,
        ..options
    };
    assert!(matches!(
        fit_skin(&model, &s.skin, &unoriented),
        Err(FitError::FieldOfView(_))
    ));
}
