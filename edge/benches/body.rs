//! The body model and its fit, on a synthetic frame (female, 1.65 m, BMI 23, clean; all
//! data synthetic): linear blend skinning of the whole skin (baseline: shaping the body from
//! its macros, which every fit evaluation of a new shape pays), the keypoint-only fit
//! (target under 50 ms), and the fit with skin terms; plus the frame's rendering.
//!
//! `cargo bench -p same-edge --bench body`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, fit_observation};
use same_edge::synth::{SceneOptions, Sex, SubjectSpec, render, shape_subject};
use same_schemas::{Envelope, examples};

fn bench(c: &mut Criterion) {
    let model = BodyModel::committed().expect("committed body model");
    let subject =
        shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.65, 23.0)).expect("subject");
    let options = SceneOptions::default();
    let frame = render(&model, &subject, &options).expect("frame");
    let shaped = model.shape(&subject.macros).expect("shape");
    let pose = frame.truth.pose.clone();
    let global = shaped.forward_kinematics(&pose).expect("fk");
    let observation = frame.to_observation(Envelope::new(examples::route(), examples::producer()));
    let mut keypoints_only = observation.clone();
    keypoints_only.skin = None;
    let fit_options = FitOptions::default();

    let mut group = c.benchmark_group("body");
    group.sample_size(10);
    group.bench_function("shape (macro blending + rest rig)", |b| {
        b.iter(|| black_box(model.shape(black_box(&subject.macros)).expect("shape")))
    });
    group.bench_function("forward kinematics", |b| {
        b.iter(|| black_box(shaped.forward_kinematics(black_box(&pose)).expect("fk")))
    });
    let mut out = Vec::new();
    group.bench_function("LBS (whole skin)", |b| {
        b.iter(|| {
            shaped.skin_into(black_box(&global), &mut out).expect("lbs");
            black_box(out.len())
        })
    });
    group.bench_function("fit, keypoints only", |b| {
        b.iter(|| {
            black_box(
                fit_observation(&model, black_box(&keypoints_only), &fit_options).expect("fit"),
            )
            .quality()
        })
    });
    group.bench_function("fit, keypoints and skin", |b| {
        b.iter(|| {
            black_box(fit_observation(&model, black_box(&observation), &fit_options).expect("fit"))
                .quality()
        })
    });
    group.bench_function("render 320x480 frame", |b| {
        b.iter(|| black_box(render(&model, &subject, black_box(&options)).expect("render")))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
