//! Synthetic RGB-D frames and the fit-recovery study. Every figure here is synthetic.
//!
//! The smoke tests run in CI; the full study (`full_recovery_study`, ignored) writes the
//! table of `docs/results/body.md`:
//! `cargo test -p same-edge --test body_synth -- --ignored --nocapture`.

use nalgebra::Point3;
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, ObservedInputs, fit_observation};
use same_edge::synth::study::{self, Case, Condition};
use same_edge::synth::{
    PixelLabel, SceneOptions, Sex, Side, SubjectSpec, png, render, shape_subject,
};
use same_schemas::{DepthStatus, Envelope, KeypointName, ObservationSource, Validate, examples};

fn envelope() -> Envelope {
    Envelope::new(examples::route(), examples::producer())
}

fn model() -> BodyModel {
    BodyModel::committed().expect("committed body model")
}

#[test]
fn frames_are_deterministic_labelled_and_consistent() {
    let model = model();
    let subject = shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.62, 22.0)).unwrap();
    assert!((subject.height_m - 1.62).abs() < 0.01, "{subject:?}");
    assert!((subject.bmi - 22.0).abs() < 0.5, "{subject:?}");
    let options = SceneOptions::hard(7);
    let a = render(&model, &subject, &options).unwrap();
    let b = render(&model, &subject, &options).unwrap();
    assert_eq!(a, b, "same seed, same frame");
    let c = render(&model, &subject, &SceneOptions::hard(8)).unwrap();
    assert_ne!(a.depth_mm, c.depth_mm, "another seed, another frame");

    let n = (a.intrinsics.width * a.intrinsics.height) as usize;
    assert_eq!((a.depth_mm.len(), a.rgb.len(), a.mask.len()), (n, n, n));
    // Body, bed and occluder are all in view; body pixels are skin-coloured, not bed-coloured.
    for label in [PixelLabel::Body, PixelLabel::Bed, PixelLabel::Occluder] {
        assert!(a.mask.contains(&label), "{label:?}");
    }
    // About 20 % of the body pixels lost their depth.
    let coverage = a.body_depth_coverage();
    assert!((0.72..0.88).contains(&coverage), "coverage {coverage}");
    // Depth agrees with the skin points: every point back-projects its pixel's depth.
    let w = a.intrinsics.width as usize;
    for (i, p) in a.skin_points.iter().enumerate() {
        if let Some(p) = p {
            assert_eq!(a.mask[i], PixelLabel::Body);
            assert!((p.z * 1000.0 - f64::from(a.depth_mm[i])).abs() < 1e-6);
            let _ = i % w;
        }
    }
    // The depth of body pixels matches the true skin: the nearest true skin vertex is close.
    let truth = &a.truth.skin;
    let mut far = 0;
    let mut checked = 0;
    for p in a.skin_points.iter().flatten().step_by(97) {
        let d = truth
            .iter()
            .map(|q| (q - p).norm())
            .fold(f64::INFINITY, f64::min);
        checked += 1;
        if d > 0.03 {
            far += 1;
        }
    }
    assert!(
        checked > 50 && far * 20 < checked,
        "{far} of {checked} far from the skin"
    );

    // Keypoints: surface points in front of the joints; the occluded arm's are flagged.
    let obs = a.to_observation(envelope());
    obs.validate().unwrap();
    assert!(obs.synthetic);
    assert_eq!(obs.source, ObservationSource::Synthetic);
    let k = |name| obs.keypoints_3d.iter().find(|k| k.name == name).unwrap();
    assert_eq!(k(KeypointName::LeftWrist).depth, DepthStatus::Inconsistent);
    assert!(k(KeypointName::LeftWrist).confidence < 0.3);
    let hip = model.joint_index("upperleg01.R").unwrap();
    let right_hip = k(KeypointName::RightHip);
    assert_eq!(right_hip.depth, DepthStatus::Measured);
    let joint = a.truth.joint_heads[hip];
    // The camera sees the hip from the front: the keypoint lies nearer to the camera.
    assert!(
        right_hip.position[2] < joint.z - 0.03,
        "keypoint z {} joint z {}",
        right_hip.position[2],
        joint.z
    );
    a.to_camera_frame(envelope(), 1).validate().unwrap();

    // The skin cloud triangulates to an outward (camera-facing) partial mesh.
    let inputs = ObservedInputs::new(&obs).unwrap();
    assert_eq!(inputs.camera_centre, Some(Point3::origin()));
    let skin = inputs.skin.unwrap();
    let facing = skin.normals().iter().filter(|n| n.z < 0.0).count();
    assert!(
        facing * 10 > skin.normals().len() * 9,
        "{facing} of {}",
        skin.normals().len()
    );

    // PNG round trip of the depth image.
    let dir = tempfile::tempdir().unwrap();
    a.write_images(dir.path()).unwrap();
    let (w, h, depth) = png::read_depth_mm(&dir.path().join("depth.png")).unwrap();
    assert_eq!((w, h), (a.intrinsics.width, a.intrinsics.height));
    assert_eq!(depth, a.depth_mm);
}

/// The CI version of the study: one subject per condition, at the ends of the adult range.
#[test]
fn recovery_smoke() {
    let model = model();
    let cases = [
        Case {
            subject: study::subject(Sex::Female, 1.55, 18.0),
            condition: Condition::Clean,
            seed: 11,
        },
        Case {
            subject: study::subject(Sex::Male, 1.90, 34.0),
            condition: Condition::Hard,
            seed: 12,
        },
    ];
    let options = FitOptions::default();
    let results: Vec<_> = cases
        .iter()
        .map(|c| study::run_case(&model, c, &options, &envelope()).unwrap())
        .collect();
    eprintln!("{}", study::table(&results));
    assert!(results[0].median_m < 0.010, "clean {:?}", results[0]);
    assert!(results[1].median_m < 0.025, "hard {:?}", results[1]);
}

#[test]
fn occluding_the_right_arm_hides_its_keypoints() {
    let model = model();
    let subject = shape_subject(&model, &SubjectSpec::new(Sex::Male, 1.8, 25.0)).unwrap();
    let options = SceneOptions {
        occlude_arm: Some(Side::Right),
        ..SceneOptions::default()
    };
    let frame = render(&model, &subject, &options).unwrap();
    let status = |name| {
        frame
            .keypoints_3d
            .iter()
            .find(|k| k.name == name)
            .map(|k| k.depth)
    };
    assert_eq!(
        status(KeypointName::RightElbow),
        Some(DepthStatus::Inconsistent)
    );
    assert_eq!(status(KeypointName::LeftElbow), Some(DepthStatus::Measured));
    let fitted = fit_observation(
        &model,
        &frame.to_observation(envelope()),
        &FitOptions::default(),
    )
    .unwrap();
    let (median, _) = study::trunk_error(&model, &fitted, &frame.truth.joint_heads).unwrap();
    assert!(median < 0.015, "median {median}");
}

/// The full study over the adult range; writes the table for `docs/results/body.md`.
#[test]
#[ignore = "full study, minutes: run with -- --ignored --nocapture"]
fn full_recovery_study() {
    let model = model();
    let subjects = study::grid(&[1.50, 1.65, 1.80, 2.00], &[16.0, 22.0, 30.0, 40.0]);
    let options = FitOptions::default();
    let mut results = Vec::new();
    let t = std::time::Instant::now();
    for (i, subject) in subjects.iter().enumerate() {
        for condition in [Condition::Clean, Condition::Hard] {
            let case = Case {
                subject: *subject,
                condition,
                seed: 1000 + i as u64,
            };
            results.push(study::run_case(&model, &case, &options, &envelope()).unwrap());
        }
    }
    println!("{}", study::table(&results));
    println!("total {:.1} s", t.elapsed().as_secs_f64());
    let clean = same_schemas::stats::median(
        results
            .iter()
            .filter(|r| r.case.condition == Condition::Clean)
            .map(|r| r.median_m),
    )
    .expect("clean cases");
    let hard = same_schemas::stats::median(
        results
            .iter()
            .filter(|r| r.case.condition == Condition::Hard)
            .map(|r| r.median_m),
    )
    .expect("hard cases");
    assert!(clean < 0.010, "clean {clean}");
    assert!(hard < 0.025, "hard {hard}");
}

/// Bad observations give typed errors that say what was wrong.
#[test]
fn bad_observations_are_typed_errors() {
    use same_edge::body::fit::FitError;
    use same_edge::mesh_io::MeshError;
    use same_schemas::SkinSurface;

    let model = model();
    let subject = shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.65, 23.0)).unwrap();
    let frame = render(&model, &subject, &SceneOptions::default()).unwrap();
    let good = frame.to_observation(envelope());
    let options = FitOptions::default();
    let message = |r: Result<_, FitError>| match r {
        Ok(_) => panic!("accepted"),
        Err(e) => (e.to_string(), e),
    };

    // NaN in a keypoint: the schema check names the field.
    let mut nan = good.clone();
    nan.keypoints_3d[0].position[1] = f64::NAN;
    let (text, e) = message(fit_observation(&model, &nan, &options));
    assert!(matches!(e, FitError::Observation(_)), "{e:?}");
    assert!(text.contains("keypoints_3d[0].position"), "{text}");

    // Missing keypoints and no skin.
    let mut few = good.clone();
    few.skin = None;
    few.keypoints_3d.truncate(3);
    let (text, e) = message(fit_observation(&model, &few, &options));
    assert!(
        matches!(
            e,
            FitError::TooFewKeypoints {
                usable: 3,
                needed: 6
            }
        ),
        "{e:?}"
    );
    assert!(text.contains("3 usable keypoints"), "{text}");

    // Degenerate confidences: all zero.
    let mut zero = few.clone();
    zero.keypoints_3d = good.keypoints_3d.clone();
    for k in &mut zero.keypoints_3d {
        k.confidence = 0.0;
    }
    let (_, e) = message(fit_observation(&model, &zero, &options));
    assert!(
        matches!(e, FitError::TooFewKeypoints { usable: 0, .. }),
        "{e:?}"
    );

    // An empty skin cloud.
    let mut empty = good.clone();
    if let Some(SkinSurface::OrganizedCloud { points, .. }) = &mut empty.skin {
        points.iter_mut().for_each(|p| *p = None);
    }
    let (text, e) = message(fit_observation(&model, &empty, &options));
    assert!(
        matches!(e, FitError::SkinTooSmall { vertices: 0, .. }),
        "{e:?}"
    );
    assert!(text.contains("0 vertices"), "{text}");

    // A skin in millimetres given as metres: beyond the schema's coordinate range.
    let scaled = |factor: f32| {
        let mut o = good.clone();
        if let Some(SkinSurface::OrganizedCloud { points, .. }) = &mut o.skin {
            points
                .iter_mut()
                .flatten()
                .for_each(|p| *p = p.map(|c| c * factor));
        }
        o.keypoints_3d.clear();
        o
    };
    let (text, e) = message(fit_observation(&model, &scaled(1000.0), &options));
    assert!(matches!(e, FitError::Observation(_)), "{e:?}");
    assert!(
        text.contains("skin.points") && text.contains("outside"),
        "{text}"
    );
    // A skin a thousand times too small (metres given as kilometres): wrongly scaled.
    let (text, e) = message(fit_observation(&model, &scaled(0.001), &options));
    assert!(
        matches!(e, FitError::Skin(MeshError::WronglyScaled { .. })),
        "{e:?}"
    );
    assert!(text.contains("wrongly scaled"), "{text}");
}
