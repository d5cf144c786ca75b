//! The TotalSegmentator example, a partial field of view (an abdominal CT from the proximal
//! femora to T11/T12), as a cohort subject: its skin from the CT, its cut-off organs left
//! out, and its conditioning skeleton fitted to the field of view (needs `../shared`; skipped
//! without it).
//!
//! `cargo test -p same-edge --test ari_fov -- --nocapture`; the training check
//! `cargo test -p same-edge --test ari_fov -- --ignored --nocapture`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Point3;
use same_edge::ari::Joint;
use same_edge::ari::cohort::Subject;
use same_edge::ari::cohort::rig::{self, Conditioning};
use same_edge::ari::import::labels::TableKind;
use same_edge::ari::import::{self, ImportConfig};
use same_edge::body::BodyModel;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/anatomy")
}

fn totalseg() -> Option<Subject> {
    let dir = same_schemas::local::require(
        data().join("totalsegmentator_example"),
        same_schemas::local::SHARED,
    )?;
    let config = ImportConfig::default();
    let s = import::segmented_ct_subject(
        "totalseg_example",
        &dir.join("seg.nii.gz"),
        &dir.join("classes.tsv"),
        TableKind::TotalSegmentator,
        &dir.join("ct.nii.gz"),
        &config,
    )
    .expect("the TotalSegmentator segmentation and its CT");
    Some(s)
}

/// The rig hip minus the femoral head of one side, in body axes: (lateral, superior,
/// posterior), metres.
fn hip_offset(rig: Point3<f64>, femoral: Point3<f64>, left: bool) -> [f64; 3] {
    let d = rig - femoral;
    [if left { d.x } else { -d.x }, d.y, -d.z]
}

#[test]
fn the_totalsegmentator_example_gets_a_skeleton_fitted_to_its_field_of_view() {
    let t = Instant::now();
    let Some(mut s) = totalseg() else { return };
    let import_s = t.elapsed().as_secs_f64();
    let keys: Vec<&str> = s.organs.keys().map(|k| k.as_str()).collect();
    eprintln!(
        "organs: {keys:?}; bones: {:?}",
        s.bones.keys().collect::<Vec<_>>()
    );
    for cut in ["liver", "spleen", "stomach", "lung_left", "lung_right"] {
        assert!(!keys.contains(&cut), "{cut} is cut off: {keys:?}");
        assert!(
            s.notes
                .iter()
                .any(|n| n.starts_with(&format!("{cut}: cut off by the field of view"))),
            "{cut}: {:?}",
            s.notes
        );
    }
    for kept in [
        "aorta",
        "inferior_vena_cava",
        "kidney_left",
        "kidney_right",
        "urinary_bladder",
    ] {
        assert!(keys.contains(&kept), "{kept}: {keys:?}");
    }
    let femoral =
        [Joint::LeftHip, Joint::RightHip].map(|j| s.skeleton.get(j).expect("femoral head"));
    let model = BodyModel::committed().unwrap();
    let t = Instant::now();
    let c = rig::condition_on_rig(&mut s, &model).unwrap();
    let fit_s = t.elapsed().as_secs_f64();
    let Conditioning::FittedToFieldOfView {
        skin_rmse_m,
        field_of_view_m,
        stature_m,
        ..
    } = c
    else {
        panic!("the TotalSegmentator skin is a partial field of view: {c:?}");
    };
    let skeleton = s.skeleton.complete().expect("complete skeleton");
    let offsets = [
        hip_offset(skeleton.joint(Joint::LeftHip), femoral[0], true),
        hip_offset(skeleton.joint(Joint::RightHip), femoral[1], false),
    ];
    eprintln!(
        "TotalSegmentator example: field of view {:.3}-{:.3} m superior-inferior, skin RMSE \
         {:.1} mm, fitted stature {:.2} m; rig hips from the femoral heads (lateral, superior, \
         posterior, mm): left {:?}, right {:?}; import {import_s:.1} s, fit {fit_s:.1} s; {}",
        field_of_view_m[0],
        field_of_view_m[1],
        skin_rmse_m * 1e3,
        stature_m,
        offsets[0].map(|v| (v * 1e3).round()),
        offsets[1].map(|v| (v * 1e3).round()),
        s.notes.last().unwrap()
    );
    assert!(skin_rmse_m < 0.02, "skin RMSE {skin_rmse_m}");
    assert!((1.3..2.1).contains(&stature_m), "stature {stature_m}");
    for o in offsets {
        let d = nalgebra::Vector3::from(o).norm();
        assert!(d < 0.08, "rig hip {d} m from the femoral head: {o:?}");
    }
}

/// Trains the prior from the shipped cohort (the library path of `same train prior`, no
/// cache, the asset kept in memory) and prints the aorta and inferior vena cava entries.
#[test]
#[ignore = "needs ../shared; minutes"]
fn the_shipped_cohort_trains_the_aorta_and_the_ivc() {
    use same_edge::ari::training::{TrainOptions, train_cohort};
    if same_schemas::local::require(data(), same_schemas::local::SHARED).is_none() {
        return;
    }
    let options = TrainOptions::recipe(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("src/ari/cohort/shipped.tsv"),
        data(),
    );
    let t = Instant::now();
    let trained = train_cohort(&options, |_| {}).unwrap();
    eprintln!(
        "trained in {:.0} s: {:?}",
        t.elapsed().as_secs_f64(),
        trained.timings
    );
    for n in &trained.registration.notes {
        eprintln!("{n}");
    }
    for o in &trained.asset.organs {
        eprintln!(
            "{}: real_subjects {}, virtual_subjects {}, rejected {}",
            o.organ.as_str(),
            o.fit.real_subjects,
            o.fit.virtual_subjects,
            o.fit.rejected
        );
    }
    for key in ["aorta", "inferior_vena_cava"] {
        let o = trained
            .asset
            .organs
            .iter()
            .find(|o| o.organ.as_str() == key)
            .unwrap_or_else(|| panic!("{key} is trained"));
        assert_eq!(o.fit.real_subjects, 1, "{key}");
        assert!(o.fit.virtual_subjects > 0, "{key}");
    }
    assert!(
        trained
            .registration
            .usable_real_subjects
            .iter()
            .any(|s| s == "totalseg_example")
    );
}

/// The same hip offsets on the ICRP phantoms (whole-body fits), for comparison.
#[test]
#[ignore = "needs ../shared; a minute"]
fn icrp_hip_offsets_for_comparison() {
    let Some(dir) =
        same_schemas::local::require(data().join("icrp110"), same_schemas::local::SHARED)
    else {
        return;
    };
    let model = BodyModel::committed().unwrap();
    for id in ["AM", "AF"] {
        let mut s = import::nifti_subject(
            id,
            &dir.join(format!("{id}.nii.gz")),
            &dir.join("labels.tsv"),
            TableKind::Icrp,
            &ImportConfig::default(),
        )
        .unwrap();
        let cut: Vec<&String> = s.notes.iter().filter(|n| n.contains("cut off")).collect();
        assert!(cut.is_empty(), "{id}: {cut:?}");
        let femoral =
            [Joint::LeftHip, Joint::RightHip].map(|j| s.skeleton.get(j).expect("femoral head"));
        let c = rig::condition_on_rig(&mut s, &model).unwrap();
        assert!(matches!(c, Conditioning::Fitted { .. }), "{c:?}");
        let skeleton = s.skeleton.complete().unwrap();
        eprintln!(
            "ICRP {id}: rig hips from the femoral heads (lateral, superior, posterior, mm): \
             left {:?}, right {:?}",
            hip_offset(skeleton.joint(Joint::LeftHip), femoral[0], true).map(|v| (v * 1e3).round()),
            hip_offset(skeleton.joint(Joint::RightHip), femoral[1], false)
                .map(|v| (v * 1e3).round()),
        );
    }
}
