//! The body model against numbers computed independently from the raw MakeHuman files
//! (`tests/body_reference.py` -> `tests/data/body_reference.json`), and the committed asset
//! against the raw reader.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, UnitQuaternion, Vector3};
use same_edge::body::asset::{self, Manifest};
use same_edge::body::{Acs, BodyModel, JointTransform, Pose};
use same_schemas::{Frame, MacroParameters, Validate};
use serde::Deserialize;

#[derive(Deserialize)]
struct Reference {
    cases: Vec<Case>,
    default_heads: BTreeMap<String, [f64; 3]>,
}

#[derive(Deserialize)]
struct Case {
    macros: Macros,
    stature_m: f64,
    vertices: BTreeMap<String, [f64; 3]>,
    heads: BTreeMap<String, [f64; 3]>,
    tails: BTreeMap<String, [f64; 3]>,
}

#[derive(Deserialize)]
struct Macros {
    gender: f64,
    age: f64,
    muscle: f64,
    weight: f64,
    height: f64,
    proportions: f64,
}

impl Macros {
    fn params(&self) -> MacroParameters {
        MacroParameters {
            gender: self.gender,
            age: self.age,
            muscle: self.muscle,
            weight: self.weight,
            height: self.height,
            proportions: self.proportions,
        }
    }
}

fn reference() -> Reference {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/body_reference.json");
    let bytes = std::fs::read(path).expect("tests/data/body_reference.json is committed");
    serde_json::from_slice(&bytes).expect("the reference parses")
}

fn committed() -> BodyModel {
    BodyModel::load(&asset::committed_dir().join(asset::ASSET_FILE))
        .expect("the committed asset loads")
}

fn dist(a: &Point3<f64>, b: &[f64; 3]) -> f64 {
    (a - Point3::from(*b)).norm()
}

const TOL_M: f64 = 1e-5;

#[test]
fn committed_asset_matches_its_manifest() {
    let dir = asset::committed_dir();
    let manifest = Manifest::read(&dir.join(asset::MANIFEST_FILE)).unwrap();
    let bytes = std::fs::read(dir.join(&manifest.file)).unwrap();
    assert_eq!(bytes.len() as u64, manifest.bytes);
    assert_eq!(same_schemas::digest::sha256_hex(&bytes), manifest.sha256);
    let model = BodyModel::from_asset_bytes(&bytes).unwrap();
    assert_eq!(model.joint_count() as u32, manifest.joints);
    assert_eq!(model.skin_vertex_count() as u32, manifest.skin_vertices);
    assert!(bytes.len() < 4 << 20, "the asset must stay a few MB");
}

#[test]
fn shapes_match_the_independent_reference() {
    let model = committed();
    for case in reference().cases {
        let shaped = model.shape(&case.macros.params()).unwrap();
        assert!((shaped.stature() - case.stature_m).abs() < TOL_M);
        for (index, expected) in &case.vertices {
            let v = &shaped.skin()[index.parse::<usize>().unwrap()];
            assert!(
                dist(v, expected) < TOL_M,
                "vertex {index}: {v} vs {expected:?}"
            );
        }
        for (bone, expected) in &case.heads {
            let joint = &shaped.rest_joints()[model.joint_index(bone).unwrap()];
            assert!(dist(&joint.head, expected) < TOL_M, "head of {bone}");
            assert!(
                dist(&joint.tail, &case.tails[bone]) < TOL_M,
                "tail of {bone}"
            );
        }
    }
}

#[test]
fn default_human_reproduces_the_rig_default_positions() {
    let model = committed();
    let average = MacroParameters {
        gender: 0.5,
        age: 0.5,
        muscle: 0.5,
        weight: 0.5,
        height: 0.5,
        proportions: 0.5,
    };
    let shaped = model.shape(&average).unwrap();
    let defaults = reference().default_heads;
    let errors: Vec<f64> = model
        .joint_names()
        .zip(shaped.rest_joints())
        .map(|(name, j)| dist(&j.head, &defaults[name]))
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let max = errors.iter().copied().fold(0.0, f64::max);
    // The data README reports 0.13 mm mean and 2 mm max over the whole rig.
    assert!(mean < 0.5e-3 && max < 2.5e-3, "mean {mean} m, max {max} m");
}

#[test]
fn rest_pose_skinning_is_the_identity_and_placement_is_rigid() {
    let model = committed();
    let shaped = model.shape(&reference().cases[2].macros.params()).unwrap();
    let n = model.joint_count();
    let rest = shaped
        .pose(&Pose::rest(n, JointTransform::identity()))
        .unwrap();
    for (a, b) in rest.skin().iter().zip(shaped.skin()) {
        assert!((a - b).norm() < 1e-12);
    }
    let r = UnitQuaternion::from_euler_angles(0.2, -0.4, 1.3);
    let t = Vector3::new(0.5, -1.0, 2.0);
    let placed = shaped
        .pose(&Pose::rest(n, JointTransform::rigid(r, t).unwrap()))
        .unwrap();
    for (a, b) in placed.skin().iter().zip(shaped.skin()) {
        assert!((a - (r * b + t)).norm() < 1e-12);
    }
    // The ACS moves with the body.
    let rest_rig = shaped.rest_rig(Frame::World, &JointTransform::identity());
    let acs0 = Acs::from_rig(&rest_rig).unwrap();
    let acs1 = Acs::from_rig(&placed.rig()).unwrap();
    assert!((acs1.origin - (r * acs0.origin + t)).norm() < 1e-12);
    assert!(((r.to_rotation_matrix() * acs0.axes).matrix() - acs1.axes.matrix()).norm() < 1e-12);
}

#[test]
fn bending_the_elbow_moves_only_the_forearm() {
    let model = committed();
    let shaped = model.shape(&reference().cases[1].macros.params()).unwrap();
    let n = model.joint_count();
    let elbow = model.joint_index("lowerarm01.L").unwrap();
    let mut pose = Pose::rest(n, JointTransform::identity());
    pose.rotations[elbow] = UnitQuaternion::from_euler_angles(1.0, 0.0, 0.0);
    let posed = shaped.pose(&pose).unwrap();
    let g = posed.joint_transforms();
    let rest = shaped.rest_joints();
    // The elbow's pivot stays; its child's head swings about it, keeping the bone length.
    assert!((g[elbow].apply(&Point3::origin()) - rest[elbow].head).norm() < 1e-12);
    let child = (0..n)
        .find(|&j| model.joint_parent(j) == Some(elbow))
        .unwrap();
    let moved = g[child].apply(&Point3::origin());
    assert!((moved - rest[child].head).norm() > 0.05);
    let len = (rest[child].head - rest[elbow].head).norm();
    assert!(((moved - rest[elbow].head).norm() - len).abs() < 1e-12);
    // The trunk and the other arm do not move.
    for name in ["spine03", "upperarm01.R", "upperleg01.L", "head"] {
        let j = model.joint_index(name).unwrap();
        assert!(
            (g[j].apply(&Point3::origin()) - rest[j].head).norm() < 1e-12,
            "{name}"
        );
    }
    let pelvis_vertex = 4223; // on the midline of the lower trunk
    assert!((posed.skin()[pelvis_vertex] - shaped.skin()[pelvis_vertex]).norm() < 1e-12);
    posed.rig().validate().unwrap();
}

#[test]
fn acs_of_the_default_human_is_upright_and_anterior() {
    let model = committed();
    let shaped = model.shape(&reference().cases[0].macros.params()).unwrap();
    let rig = shaped.rest_rig(Frame::World, &JointTransform::identity());
    let acs = Acs::from_rig(&rig).unwrap();
    // The default human stands upright facing +z with its left at +x.
    assert!(acs.axis(0).dot(&Vector3::x()) > 0.999);
    assert!(acs.axis(1).dot(&Vector3::y()) > 0.99);
    assert!(acs.axis(2).dot(&Vector3::z()) > 0.99);
    assert!(
        acs.origin.x.abs() < 1e-9,
        "symmetric rig: origin on the midline"
    );
    acs.to_transform().validate().unwrap();
    // In `body` the rest rig has its mid-hip at the origin and its left hip on +x.
    let in_body = shaped.rest_rig(Frame::Body, &acs.local_transform());
    in_body.validate().unwrap();
    let local = Acs::from_rig(&in_body).unwrap();
    assert!(local.origin.coords.norm() < 1e-12);
    assert!((local.axes.matrix() - nalgebra::Matrix3::identity()).norm() < 1e-12);
}

#[test]
fn skin_winds_outward() {
    let model = committed();
    let shaped = model.shape(&reference().cases[0].macros.params()).unwrap();
    let v = shaped.skin();
    let volume: f64 = model
        .skin_triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| v[i as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum();
    // A positive enclosed volume of a plausible size (m³) means counter-clockwise outside.
    assert!(volume > 0.03 && volume < 0.15, "volume {volume}");
}

/// The shared data directory, when present (`../shared` of the repository root).
fn shared_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    same_schemas::local::require(
        dir.join("data/anatomy/makehuman"),
        same_schemas::local::SHARED,
    )?;
    Some(dir)
}

#[test]
fn committed_asset_reproduces_the_raw_reader() {
    let Some(shared) = shared_dir() else {
        return;
    };
    let raw = BodyModel::from_makehuman(&shared.join("data/anatomy/makehuman")).unwrap();
    assert!(
        raw == committed(),
        "the committed asset is stale: rebuild it with asset::build"
    );
}
