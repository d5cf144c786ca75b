//! RGB-D to body observation on **synthetic** frames rendered by `same_edge::synth` (the body
//! model under a ceiling camera): the skin surface against the rendered skin, the lifted
//! landmarks against the rendered keypoints, and the library entry point on a `CameraFrame`.

mod camera_support;

use nalgebra::Point3;
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;
use same_edge::body::BodyModel;
use same_edge::camera::{Observer, image::RgbImage};
use same_edge::synth::{SceneOptions, Sex, SubjectSpec, SyntheticFrame, render, shape_subject};
use same_schemas::{DepthStatus, Envelope, ObservationSource, SkinSurface, Validate, examples};

fn synthetic_frame() -> (BodyModel, SyntheticFrame) {
    let model = BodyModel::committed().expect("committed body model");
    let subject =
        shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.62, 22.0)).expect("subject");
    let frame = render(&model, &subject, &SceneOptions::default()).expect("frame");
    (model, frame)
}

fn envelope() -> Envelope {
    Envelope::new(examples::route(), examples::producer())
}

fn percentile(v: &[f64], p: f64) -> f64 {
    same_schemas::stats::quantile(v, p).expect("values")
}

/// Regenerates `tests/data/camera/synthetic_supine.png`, the synthetic reference image
/// (then rerun `tools/blazepose_reference.py`).
#[test]
#[ignore = "writes the committed synthetic test image"]
fn write_synthetic_test_image() {
    let (_, frame) = synthetic_frame();
    let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
    same_edge::synth::png::write_rgb(
        &camera_support::data_dir().join("synthetic_supine.png"),
        w,
        h,
        &frame.rgb,
    )
    .unwrap();
}

#[test]
fn committed_synthetic_image_is_the_render() {
    let (_, frame) = synthetic_frame();
    let img = camera_support::image("synthetic_supine.png");
    let rendered = RgbImage::new(
        frame.intrinsics.width as usize,
        frame.intrinsics.height as usize,
        frame.rgb.iter().flatten().copied().collect(),
    )
    .unwrap();
    assert_eq!(
        img, rendered,
        "the committed synthetic image is today's render"
    );
}

#[test]
fn synthetic_frame_observation_matches_the_rendered_body() {
    let Some(dir) = camera_support::model_dir() else {
        return;
    };
    let observer = Observer::load(&dir).unwrap();
    let (model, frame) = synthetic_frame();
    let camera_frame = frame.to_camera_frame(envelope(), 1);
    let obs = observer.observe(&camera_frame, envelope()).unwrap();
    obs.validate().unwrap();
    let again = observer.observe(&camera_frame, envelope()).unwrap();
    assert_eq!(
        (&obs.keypoints_2d, &obs.keypoints_3d, &obs.skin),
        (&again.keypoints_2d, &again.keypoints_3d, &again.skin),
        "same frame, same models: bit-identical content"
    );
    assert_eq!(obs.source, ObservationSource::Synthetic);
    assert!(obs.synthetic);
    assert_eq!(
        obs.camera_message.as_ref(),
        Some(&camera_frame.envelope.message_id)
    );
    assert_eq!(obs.keypoints_3d.len(), 33);

    // Skin: every mesh vertex against the rendered (posed, perturbed) skin.
    let Some(SkinSurface::Mesh { mesh }) = &obs.skin else {
        panic!("a mesh skin")
    };
    let truth = TriMesh::new(
        frame
            .truth
            .skin
            .iter()
            .map(same_edge::convert::point_to_parry)
            .collect(),
        model.skin_triangles().to_vec(),
    )
    .unwrap();
    let d: Vec<f64> = mesh
        .vertices
        .iter()
        .map(|v| {
            f64::from(
                truth.distance_to_local_point(parry3d::math::Vector::new(v[0], v[1], v[2]), true),
            )
        })
        .collect();
    let within = d.iter().filter(|x| **x <= 0.005).count() as f64 / d.len() as f64;
    let (p50, p95) = (percentile(&d, 0.5), percentile(&d, 0.95));
    println!(
        "synthetic skin: {} vertices, {} triangles; distance to the rendered skin median {:.2} mm, p95 {:.2} mm, {:.1} % within 5 mm",
        mesh.vertices.len(),
        mesh.triangles.len(),
        p50 * 1e3,
        p95 * 1e3,
        within * 100.0
    );
    assert!(
        p95 <= 0.005,
        "95 % of the skin points within 5 mm of the rendered skin"
    );
    // Normals face the camera (outward for a body seen from the front).
    let normals = mesh.normals.as_ref().unwrap();
    let facing = mesh
        .vertices
        .iter()
        .zip(normals)
        .filter(|(p, n)| p[0] * n[0] + p[1] * n[1] + p[2] * n[2] < 0.0)
        .count() as f64
        / normals.len() as f64;
    println!("normals toward the camera: {:.1} %", facing * 100.0);
    assert!(facing > 0.97);

    // Landmarks: lifted positions against the rendered keypoints of the same name.
    let mut errors = Vec::new();
    for k in obs
        .keypoints_3d
        .iter()
        .filter(|k| k.depth == DepthStatus::Measured)
    {
        if let Some(t) = frame.keypoints_3d.iter().find(|t| t.name == k.name) {
            let e = (Point3::from(k.position) - Point3::from(t.position)).norm();
            errors.push((k.name, e));
        }
    }
    let e: Vec<f64> = errors.iter().map(|(_, e)| *e).collect();
    let (m50, m_max) = (percentile(&e, 0.5), percentile(&e, 1.0));
    println!(
        "lifted landmarks vs rendered keypoints ({} measured, matched): median {:.1} mm, max {:.1} mm",
        e.len(),
        m50 * 1e3,
        m_max * 1e3
    );
    for (n, e) in &errors {
        println!("  {:<16} {:6.1} mm", n.as_str(), e * 1e3);
    }
    assert!(
        e.len() >= 8,
        "most rendered keypoints are lifted with measured depth"
    );
    assert!(m50 < 0.05, "median landmark error under 5 cm");
}
