//! ARI end to end: the committed prior loads, matches its manifest and instantiates on the
//! body model's rest rig; `build_prior_v2` (ignored: needs `data/anatomy`) regenerates it.

use std::path::{Path, PathBuf};
use std::time::Instant;

use same_edge::ari::bones::BONE_GROUPS;
use same_edge::ari::cohort::{CohortManifest, virtual_population};
use same_edge::ari::import::ImportConfig;
use same_edge::ari::instantiate::{PRIOR_V2, PRIOR_V2_MANIFEST};
use same_edge::ari::prior::{self, PriorAsset, TrainConfig, sha256_hex};
use same_edge::ari::regress::Method;
use same_edge::ari::{AriError, Options, Prior, Skeleton};
use same_edge::body::{BodyModel, JointTransform};
use same_schemas::vocab::{LabelSource, OrganKey, organ_for_label};
use same_schemas::{Frame, MacroParameters, Validate};

const SEED: u64 = 20_240_110;
const VIRTUAL_PER_SUBJECT: usize = 24;
const RIDGE_LAMBDA: f64 = 1e-3;

fn manifest() -> serde_json::Value {
    serde_json::from_str(PRIOR_V2_MANIFEST).expect("manifest is JSON")
}

#[test]
fn committed_prior_matches_its_manifest() {
    let m = manifest();
    assert_eq!(m["sha256"].as_str().unwrap(), sha256_hex(PRIOR_V2));
    assert_eq!(m["bytes"].as_u64().unwrap(), PRIOR_V2.len() as u64);
    assert!(PRIOR_V2.len() < 2_000_000);
    let asset = PriorAsset::from_bytes(PRIOR_V2).unwrap();
    assert_eq!(
        asset.to_bytes().unwrap(),
        PRIOR_V2,
        "the asset is in canonical form"
    );
}

fn rest_skeleton() -> Skeleton {
    let model = BodyModel::from_asset_bytes(include_bytes!("../assets/body_model_v1.bin"))
        .expect("committed body model");
    let macros = MacroParameters {
        gender: 1.0,
        age: 0.5,
        muscle: 0.5,
        weight: 0.5,
        height: 0.5,
        proportions: 0.5,
    };
    let shaped = model.shape(&macros).expect("valid macros");
    let rig = shaped.rest_rig(Frame::World, &JointTransform::identity());
    Skeleton::from_rig(&rig).expect("the rest rig has the whitelist joints")
}

#[test]
fn prior_instantiates_valid_organs_on_the_body_model_fast() {
    let prior = Prior::v2().unwrap();
    let skeleton = rest_skeleton();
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

#[test]
fn unknown_organ_and_bad_assets_are_typed_errors() {
    let prior = Prior::v2().unwrap();
    let stomach = OrganKey::new("stomach").unwrap();
    let err = prior.instantiate_organ(&rest_skeleton(), stomach, Options::default());
    assert!(matches!(err, Err(AriError::UnknownOrgan(_))));
    assert!(matches!(Prior::from_bytes(b"{}"), Err(AriError::Asset(_))));
}

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/anatomy")
}

/// Regenerates `edge/assets/ari_prior_v2.json` and its manifest from `data/anatomy`:
/// `cargo test -p same-edge --test ari -- --ignored build_prior_v2`.
#[test]
#[ignore = "needs data/anatomy; regenerates the committed prior"]
fn build_prior_v2() {
    let data = data().canonicalize().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = data.display();
    std::fs::write(
        dir.path().join("cohort.tsv"),
        format!(
            "subject\tkind\tpath\tlabels\ttable\n\
             icrp_am\tnifti\t{d}/icrp110/AM.nii.gz\t{d}/icrp110/labels.tsv\ticrp\n\
             icrp_af\tnifti\t{d}/icrp110/AF.nii.gz\t{d}/icrp110/labels.tsv\ticrp\n\
             totalseg_example\tnifti\t{d}/totalsegmentator_example/seg.nii.gz\t{d}/totalsegmentator_example/classes.tsv\ttotalsegmentator\n\
             hubmap_vh_male\tmeshes\t{d}/hubmap_vh_male\t-\t-\n"
        ),
    )
    .unwrap();
    let t = Instant::now();
    let real = CohortManifest::read(dir.path())
        .unwrap()
        .import(&ImportConfig::default())
        .unwrap();
    eprintln!("import: {:?}", t.elapsed());
    for s in &real {
        eprintln!(
            "{}: organs {:?}, bones {:?}, skin {}, missing joints {:?}, notes {:?}",
            s.id,
            s.organs.keys().map(|k| k.as_str()).collect::<Vec<_>>(),
            s.bones.keys().collect::<Vec<_>>(),
            s.skin.as_ref().map_or(0, |m| m.vertices().len()),
            s.skeleton.missing(),
            s.notes
        );
    }
    let mut subjects = real.clone();
    for s in &real {
        if s.skeleton.complete().is_ok() {
            subjects.extend(virtual_population::generate(s, VIRTUAL_PER_SUBJECT, SEED).unwrap());
        }
    }
    let paper = [
        "aorta",
        "bladder",
        "heart",
        "left kidney",
        "right kidney",
        "liver",
        "lung",
        "pancreas",
        "spleen",
        "thyroid",
    ];
    let mut organs: Vec<OrganKey> = paper
        .iter()
        .flat_map(|p| organ_for_label(LabelSource::Paper, p))
        .chain(OrganKey::new("lung_right"))
        .chain(OrganKey::new("inferior_vena_cava"))
        .collect();
    let mut seen = Vec::new();
    organs.retain(|k| {
        let new = !seen.contains(k);
        seen.push(*k);
        new
    });
    let trainable: Vec<OrganKey> = organs
        .into_iter()
        .filter(|k| {
            let ok = subjects
                .iter()
                .any(|s| s.organs.contains_key(k) && s.skeleton.complete().is_ok());
            if !ok {
                eprintln!(
                    "{}: no subject with a complete skeleton has it; not in the prior",
                    k.as_str()
                );
            }
            ok
        })
        .collect();
    let config = TrainConfig {
        reference: "icrp_am".into(),
        organs: trainable,
        // OLS on the near-collinear features of a two-subject population extrapolates
        // wildly on a body-model rig; a small ridge penalty keeps the regressors bounded.
        method: Method::Ridge {
            lambda: RIDGE_LAMBDA,
        },
        seed: Some(SEED),
        bones: BONE_GROUPS.to_vec(),
        baseline_organs: ["liver", "kidney_right", "kidney_left"]
            .iter()
            .filter_map(|k| OrganKey::new(k))
            .collect(),
        sources: vec![
            "data/anatomy/icrp110 AM, AF (ICRP Publication 110)".into(),
            format!("virtual population: {VIRTUAL_PER_SUBJECT} per real subject, seed {SEED}"),
        ],
    };
    let t = Instant::now();
    let asset = prior::train(&subjects, &config).unwrap();
    eprintln!("train: {:?}", t.elapsed());
    for o in &asset.organs {
        eprintln!(
            "{}: joints {:?}, real {}, virtual {}, rejected {}, sigma_pos mm {:.1?}, sigma_scale {:.3?}",
            o.organ.as_str(),
            o.fit.joints.joints(),
            o.fit.real_subjects,
            o.fit.virtual_subjects,
            o.fit.rejected,
            o.fit.sigma2_pos.map(|v| v.sqrt() * 1e3),
            o.fit.sigma2_scale.map(f64::sqrt)
        );
    }
    for b in &asset.bones {
        eprintln!(
            "{}: joints {:?}, template {} vertices / {} triangles, real {}, virtual {}, sigma_pos mm {:.1?}",
            b.bone,
            b.fit.joints.joints(),
            b.fit.template_vertices.len(),
            b.fit.template_triangles.len(),
            b.fit.real_subjects,
            b.fit.virtual_subjects,
            b.fit.sigma2_pos.map(|v| v.sqrt() * 1e3),
        );
    }
    let bytes = asset.to_bytes().unwrap();
    let again = prior::train(&subjects, &config)
        .unwrap()
        .to_bytes()
        .unwrap();
    assert_eq!(bytes, again, "training is deterministic");
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    std::fs::write(assets.join("ari_prior_v2.json"), &bytes).unwrap();
    let manifest = serde_json::json!({
        "name": "ari_prior",
        "format_version": prior::FORMAT_VERSION,
        "file": "ari_prior_v2.json",
        "bytes": bytes.len(),
        "sha256": sha256_hex(&bytes),
        "citation": prior::ICRP_CITATION,
        "organs": asset.organs.len(),
        "bones": asset.bones.iter().map(|b| b.bone.as_str()).collect::<Vec<_>>(),
    });
    let mut text = serde_json::to_string_pretty(&manifest).unwrap();
    text.push('\n');
    std::fs::write(assets.join("ari_prior_v2.manifest.json"), text).unwrap();
}
