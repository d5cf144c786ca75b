//! The camera front end: BlazePose per frame (detector + landmark model, with MediaPipe's
//! pre- and post-processing) on a public-domain photograph, each model alone, and the RGB-D
//! stage (landmark lifting, masking, hole filling, smoothing, meshing, normals) at 640 x 480
//! on a **synthetic** frame of the body model.
//!
//! The models run twice: on the default direct convolution kernels and on candle's generic
//! `conv2d` (`ConvPath::Candle`), the baseline, measured in the same run; their outputs
//! agree to the last bits (`camera_blazepose` tests the bound).
//!
//! `cargo bench -p same-edge --bench camera` (needs the fetched BlazePose models).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use same_edge::body::BodyModel;
use same_edge::camera::tflite::ConvPath;
use same_edge::camera::{BlazePose, Observer, frame, image};
use same_edge::synth::{PinholeCamera, SceneOptions, Sex, SubjectSpec, render, shape_subject};
use same_schemas::{Envelope, examples};

fn models() -> PathBuf {
    same_schemas::local::models_dir().join("blazepose")
}

fn bench(c: &mut Criterion) {
    let observer = Observer::load(&models()).expect("BlazePose (fetch the models)");
    let bp = observer.blazepose();
    let baseline = BlazePose::load(&models())
        .expect("BlazePose")
        .with_conv_path(ConvPath::Candle);
    let photo = image::read_png(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/camera/astronaut.png"),
        &Default::default(),
    )
    .expect("test image");
    let det_in = photo.nearest_tensor(224, 2.0 / 255.0, -1.0);
    let lm_in = photo.nearest_tensor(256, 1.0 / 255.0, 0.0);

    let mut group = c.benchmark_group("blazepose");
    group.sample_size(10);
    for (path, bp) in [("direct", bp), ("candle conv2d", &baseline)] {
        group.bench_function(format!("detector model (224 x 224), {path}"), |b| {
            b.iter(|| black_box(bp.run_detector(black_box(&det_in)).expect("detector")))
        });
        group.bench_function(format!("landmark model (256 x 256), {path}"), |b| {
            b.iter(|| black_box(bp.run_landmarker(black_box(&lm_in)).expect("landmarks")))
        });
        group.bench_function(
            format!("per frame (detector + landmarks, 320 x 320 photo), {path}"),
            |b| b.iter(|| black_box(bp.estimate(black_box(&photo)).expect("pose"))),
        );
    }
    group.finish();

    // A 640 x 480 synthetic frame (70 degree vertical field of view).
    let model = BodyModel::committed().expect("body model");
    let subject =
        shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.62, 22.0)).expect("subject");
    let options = SceneOptions {
        camera: PinholeCamera::with_fov(640, 480, 70f64.to_radians()).expect("camera"),
        bed_distance_m: 2.4,
        ..SceneOptions::default()
    };
    let synthetic = render(&model, &subject, &options).expect("frame");
    let envelope = Envelope::new(examples::route(), examples::producer());
    let camera_frame = synthetic.to_camera_frame(envelope.clone(), 1);
    let (rgb, depth) = frame::images(&camera_frame).expect("images");
    let pose = bp
        .estimate(&rgb)
        .expect("pose")
        .expect("a person in the synthetic frame");
    let k = synthetic.intrinsics;
    let mut group = c.benchmark_group("rgbd");
    group.sample_size(10);
    group.bench_function("RGB-D to observation, given the pose (640 x 480)", |b| {
        b.iter(|| {
            black_box(
                observer
                    .observe_pose(black_box(&pose), &depth, &k, true, envelope.clone())
                    .expect("observation"),
            )
        })
    });
    group.bench_function("whole frame: CameraFrame to observation (640 x 480)", |b| {
        b.iter(|| {
            black_box(
                observer
                    .observe(black_box(&camera_frame), envelope.clone())
                    .expect("observation"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
