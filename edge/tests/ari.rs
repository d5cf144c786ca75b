//! ARI end to end: the committed prior loads, matches its manifest and instantiates on the
//! body model's rest rig; `build_prior_v3` (ignored: needs `data/anatomy`) regenerates it.

mod ari_support;

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Matrix3, Point3, Vector3};
use same_edge::ari::import::labels::{LabelTable, TableKind};
use same_edge::ari::import::volume::{Affine, LabelVolume};
use same_edge::ari::import::{ImportConfig, volume_subject};
use same_edge::ari::instantiate::{PRIOR, PRIOR_MANIFEST};
use same_edge::ari::prior::{self, PriorAsset};
use same_edge::ari::skeleton::{Joint, PartialSkeleton};
use same_edge::ari::{AriError, Options, Prior, Skeleton};
use same_edge::body::{BodyModel, JointTransform};
use same_schemas::digest::sha256_hex;
use same_schemas::vocab::OrganKey;
use same_schemas::{Frame, MacroParameters, Validate};

fn manifest() -> serde_json::Value {
    serde_json::from_str(PRIOR_MANIFEST).expect("manifest is JSON")
}

#[test]
fn committed_prior_matches_its_manifest() {
    let m = manifest();
    assert_eq!(m["sha256"].as_str().unwrap(), sha256_hex(PRIOR));
    assert_eq!(m["bytes"].as_u64().unwrap(), PRIOR.len() as u64);
    assert!(PRIOR.len() < 2_000_000);
    let asset = PriorAsset::from_bytes(PRIOR).unwrap();
    assert_eq!(
        asset.to_bytes().unwrap(),
        PRIOR,
        "the asset is in canonical form"
    );
}

/// The committed prior holds the paper's 11 structures (its "lung" as both lungs); the
/// aorta and the inferior vena cava, which only the TotalSegmentator example labels, rest on
/// that one real subject, say so in every `AnatomyState`, and have their template placed on
/// it (the reference, ICRP AM, lacks them).
#[test]
fn committed_prior_holds_every_paper_organ_and_flags_the_single_subject_ones() {
    let asset = PriorAsset::from_bytes(PRIOR).unwrap();
    let keys: Vec<&str> = asset.organs.iter().map(|o| o.organ.as_str()).collect();
    let paper: Vec<OrganKey> = same_edge::ari::recipe::paper_organs();
    assert_eq!(keys.len(), paper.len(), "{keys:?}");
    assert!(paper.iter().all(|k| keys.contains(&k.as_str())), "{keys:?}");
    assert_eq!(asset.reference.subject, "icrp_am");
    let prior = Prior::committed().unwrap();
    let organs = prior.instantiate(&ari_support::rest_skeleton(), Options::default());
    for o in &asset.organs {
        let single = ["aorta", "inferior_vena_cava"].contains(&o.organ.as_str());
        let state = organs.iter().find(|s| s.organ == o.organ).unwrap();
        assert_eq!(state.single_subject_prior, single, "{}", o.organ.as_str());
        if single {
            assert_eq!(o.fit.real_subjects, 1);
            assert_eq!(o.placed_on.as_deref(), Some("totalseg_example"));
        } else {
            assert!(o.fit.real_subjects >= 2, "{}", o.organ.as_str());
            assert_eq!(o.placed_on, None, "{}", o.organ.as_str());
        }
    }
}

#[test]
fn prior_instantiates_valid_organs_on_the_body_model_fast() {
    let prior = Prior::committed().unwrap();
    let skeleton = ari_support::rest_skeleton();
    let organs = prior.instantiate(&skeleton, Options { meshes: true });
    assert_eq!(organs.len(), prior.organs().count());
    let acs = skeleton.acs();
    for o in &organs {
        o.validate()
            .unwrap_or_else(|e| panic!("{}: {e}", o.organ.as_str()));
        assert!(o.landmarks[0].location.is_whole());
        // Every organ lies in the trunk: between 0.3 m below mid-hip and 0.3 m above the shoulders.
        let local = acs.to_local(&o.centroid.into());
        assert!(
            (-0.3..0.9).contains(&local.y),
            "{}: {local}",
            o.organ.as_str()
        );
    }
    let by = |k: &str| {
        let key = OrganKey::new(k).unwrap();
        organs
            .iter()
            .find(|o| o.organ == key)
            .map(|o| acs.to_local(&o.centroid.into()))
    };
    if let (Some(liver), Some(spleen)) = (by("liver"), by("spleen")) {
        assert!(
            liver.x < spleen.x,
            "liver on the subject's right of the spleen"
        );
    }
    if let (Some(bladder), Some(heart)) = (by("urinary_bladder"), by("heart")) {
        assert!(bladder.y < heart.y);
    }
    // The skeleton prior: every bone group, valid world meshes, in anatomical order.
    let bones = prior.instantiate_bones(&skeleton);
    let names: Vec<&str> = bones.iter().map(|b| b.bone.as_str()).collect();
    assert_eq!(names, ["rib_cage", "sternum", "spine", "pelvis", "sacrum"]);
    let centre = |name: &str| {
        let b = bones.iter().find(|b| b.bone == name).unwrap();
        b.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        let n = b.mesh.vertices.len() as f64;
        let sum = b
            .mesh
            .vertices
            .iter()
            .fold(nalgebra::Vector3::zeros(), |acc, v| {
                acc + nalgebra::Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
            });
        acs.to_local(&nalgebra::Point3::from(sum / n))
    };
    let (ribs, sternum, spine, pelvis) = (
        centre("rib_cage"),
        centre("sternum"),
        centre("spine"),
        centre("pelvis"),
    );
    assert!(pelvis.y < ribs.y, "pelvis below the rib cage");
    assert!(sternum.z > spine.z + 0.05, "sternum anterior to the spine");
    if let Some(liver) = by("liver") {
        assert!(
            liver.y < sternum.y && liver.y > pelvis.y,
            "liver between sternum and pelvis"
        );
    }
    // Determinism and speed (all organs, no meshes).
    let again = prior.instantiate(&skeleton, Options { meshes: true });
    assert_eq!(organs, again);
    let n = 200;
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(prior.instantiate(&skeleton, Options::default()));
    }
    let per_call = t.elapsed() / n;
    eprintln!("instantiate {} organs: {per_call:?} per call", organs.len());
    assert!(per_call.as_micros() < 1000);
}

/// The organ templates are the committed library's meshes (7-10k faces, one topology per
/// organ), and the surface landmarks (depth 1: poles, dome) are vertices of the instantiated
/// mesh, so they move with it.
#[test]
fn instantiated_organs_carry_the_template_topology_and_their_landmarks() {
    use same_edge::ari::template::library::TemplateLibrary;
    let prior = Prior::committed().unwrap();
    let library = TemplateLibrary::committed().unwrap();
    let skeleton = ari_support::rest_skeleton();
    for o in prior.instantiate(&skeleton, Options { meshes: true }) {
        let mesh = o.mesh.as_ref().unwrap();
        assert!(
            (7000..=10_000).contains(&mesh.triangles.len()),
            "{}: {} faces",
            o.organ.as_str(),
            mesh.triangles.len()
        );
        if let Some(t) = library.get(o.organ) {
            assert_eq!(mesh.triangles, t.triangles, "{}", o.organ.as_str());
        }
        for l in &o.landmarks {
            if ["upper_pole", "lower_pole", "dome", "hepatic_dome"].contains(&l.location.as_str()) {
                let nearest = mesh
                    .vertices
                    .iter()
                    .map(|v| {
                        (0..3)
                            .map(|a| (f64::from(v[a]) - l.position[a]).powi(2))
                            .sum::<f64>()
                            .sqrt()
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    nearest < 1e-6,
                    "{} {}: {nearest}",
                    o.organ.as_str(),
                    l.location.as_str()
                );
            }
        }
        let pole = |k: &str| o.landmarks.iter().find(|l| l.location.as_str() == k);
        if let (Some(up), Some(down)) = (pole("upper_pole"), pole("lower_pole")) {
            let acs = skeleton.acs();
            assert!(acs.to_local(&up.position.into()).y > acs.to_local(&down.position.into()).y);
        }
    }
}

#[test]
fn unknown_organ_and_bad_assets_are_typed_errors() {
    let prior = Prior::committed().unwrap();
    let stomach = OrganKey::new("stomach").unwrap();
    let err = prior.instantiate_organ(&ari_support::rest_skeleton(), stomach, Options::default());
    assert!(matches!(err, Err(AriError::UnknownOrgan(_))));
    assert!(matches!(Prior::from_bytes(b"{}"), Err(AriError::Asset(_))));
}

#[test]
fn degenerate_rigs_are_typed_errors() {
    // Hips and shoulders on one line: no lateral cue, no ACS.
    let mut s = PartialSkeleton::default();
    s.set(Joint::LeftHip, Point3::new(0.0, 0.0, 0.0));
    s.set(Joint::RightHip, Point3::new(0.0, 0.1, 0.0));
    s.set(Joint::LeftShoulder, Point3::new(0.0, 0.5, 0.0));
    s.set(Joint::RightShoulder, Point3::new(0.0, 0.6, 0.0));
    s.set(Joint::Neck, Point3::new(0.0, 0.7, 0.0));
    assert!(matches!(s.complete(), Err(AriError::DegenerateRig(_))));
    // A non-finite joint.
    let mut joints = *ari_support::rest_skeleton().joints();
    joints[Joint::Neck.index()].x = f64::NAN;
    assert!(matches!(
        Skeleton::new(joints),
        Err(AriError::DegenerateRig(_))
    ));
    // A rig in the wrong frame, and one without the neck bone.
    let prior = Prior::committed().unwrap();
    let model = BodyModel::committed().unwrap();
    let shaped = model
        .shape(&MacroParameters {
            gender: 0.0,
            age: 0.5,
            muscle: 0.5,
            weight: 0.5,
            height: 0.5,
            proportions: 0.5,
        })
        .unwrap();
    let camera = shaped.rest_rig(Frame::Camera, &JointTransform::identity());
    assert!(matches!(
        prior.instantiate_rig(&camera, Options::default()),
        Err(AriError::DegenerateRig(_))
    ));
    let mut headless = shaped.rest_rig(Frame::World, &JointTransform::identity());
    headless.joints.retain(|j| j.name != "neck01");
    assert!(matches!(
        prior.instantiate_rig(&headless, Options::default()),
        Err(AriError::MissingJoint(Joint::Neck))
    ));
}

/// A box of body (label 2, `skin` group present) on a grid of `voxel` units per voxel.
fn body_volume(voxel: f64, filled: bool) -> LabelVolume {
    let dims = [20, 40, 12];
    let labels = (0..dims[0] * dims[1] * dims[2])
        .map(|i| {
            let (x, y, z) = (i % 20, (i / 20) % 40, i / 800);
            let inside = (2..18).contains(&x) && (2..38).contains(&y) && (2..10).contains(&z);
            if filled && inside { 2 } else { 0 }
        })
        .collect();
    let affine = Affine {
        linear: Matrix3::identity() * voxel,
        offset: Vector3::zeros(),
    };
    LabelVolume::new(dims, labels, affine).expect("a consistent volume")
}

#[test]
fn empty_and_wrong_unit_skins_are_typed_errors() {
    let table = LabelTable::parse(
        "id\tname\tgroup\n1\tSkin\tskin\n2\tResidual tissue\tresidual_soft_tissue\n",
        TableKind::Icrp,
    )
    .unwrap();
    let config = ImportConfig {
        voxel_m: 0.02,
        min_skin_ml: 1.0,
        ..ImportConfig::default()
    };
    // 2 cm voxels: a 0.3 x 0.7 x 0.15 m body imports.
    let ok = volume_subject("box", &body_volume(0.02, true), &table, &config).unwrap();
    assert!(ok.skin.is_some());
    // The same grid read as millimetres-as-metres (20 m voxels): wrong units.
    let mm = ImportConfig {
        voxel_m: 20.0,
        min_skin_ml: 1.0,
        ..ImportConfig::default()
    };
    let err = volume_subject("box_mm", &body_volume(20.0, true), &table, &mm).unwrap_err();
    assert!(matches!(err, AriError::SkinScale { .. }), "{err}");
    // No body voxels at all: an empty skin.
    let err = volume_subject("empty", &body_volume(0.02, false), &table, &config).unwrap_err();
    assert!(matches!(err, AriError::EmptySkin { .. }), "{err}");
}

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/anatomy")
}

/// Retrains the committed prior from `data/anatomy` through the library path of `same train
/// prior` (the shipped cohort manifest, the committed recipe, no cache) and checks that it
/// is bit-identical to `edge/assets/ari_prior_v3.json`; with `SAME_WRITE_PRIOR=1` it writes
/// the asset and its manifest instead:
/// `cargo test -p same-edge --test ari -- --ignored build_prior_v3 --nocapture`.
#[test]
#[ignore = "needs data/anatomy; minutes"]
fn build_prior_v3() {
    use same_edge::ari::training::{TrainOptions, train_cohort};
    let options = TrainOptions::committed_prior(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("src/ari/cohort/shipped.tsv"),
        data(),
    );
    let t = Instant::now();
    let trained = train_cohort(&options, |_| {}).unwrap();
    eprintln!("trained in {:?}: {:?}", t.elapsed(), trained.timings);
    for n in &trained.registration.notes {
        eprintln!("{n}");
    }
    let bytes = trained.bytes;
    if std::env::var_os("SAME_WRITE_PRIOR").is_some() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        std::fs::write(assets.join("ari_prior_v3.json"), &bytes).unwrap();
        let manifest = serde_json::json!({
            "name": "ari_prior",
            "format_version": prior::FORMAT_VERSION,
            "file": "ari_prior_v3.json",
            "bytes": bytes.len(),
            "sha256": sha256_hex(&bytes),
            "citation": prior::ICRP_CITATION,
            "organs": trained.asset.organs.len(),
            "bones": trained.asset.bones.iter().map(|b| b.bone.as_str()).collect::<Vec<_>>(),
        });
        let mut text = serde_json::to_string_pretty(&manifest).unwrap();
        text.push('\n');
        std::fs::write(assets.join("ari_prior_v3.manifest.json"), text).unwrap();
    } else {
        assert_eq!(
            sha256_hex(&bytes),
            sha256_hex(PRIOR),
            "retraining reproduces the committed prior bit for bit"
        );
    }
}
