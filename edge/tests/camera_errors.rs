//! Bad input to the camera front end: typed errors that say what was wrong, never a panic.
//! Includes a property test of the `.tflite` decoder on random and mutated bytes.

mod camera_support;

use proptest::prelude::*;
use same_edge::camera::tflite::write::one_op_model;
use same_edge::camera::tflite::{self, TfliteError};
use same_edge::camera::{BlazePose, CameraError, DepthImage, Observer, RgbImage};
use same_schemas::{Bytes, Envelope, ImageData, Intrinsics, PixelEncoding, examples};

fn envelope() -> Envelope {
    Envelope::new(examples::route(), examples::producer())
}

#[test]
fn an_unsupported_operator_is_named() {
    // MUL (18) is not one of the operators the interpreter runs.
    let err = tflite::schema::decode(&one_op_model(18)).unwrap_err();
    println!("{err}");
    assert!(
        matches!(&err, TfliteError::UnsupportedOp { node: 0, op } if op == "MUL"),
        "{err}"
    );
    // The same model with ADD (0) decodes (and has two inputs, which the interpreter refuses).
    let graph = tflite::schema::decode(&one_op_model(0)).unwrap();
    assert_eq!(graph.nodes.len(), 1);
    assert!(matches!(
        tflite::Interpreter::new(graph),
        Err(TfliteError::Invalid(_))
    ));
}

#[test]
fn corrupt_model_files_are_typed_errors() {
    let Some(dir) = camera_support::model_dir() else {
        return;
    };
    let bytes = std::fs::read(dir.join("pose_detection.tflite")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty", Vec::new()),
        ("text", b"this is not a model at all".to_vec()),
        ("truncated", bytes[..bytes.len() / 3].to_vec()),
        ("header only", bytes[..64].to_vec()),
    ];
    for (what, data) in cases {
        std::fs::write(tmp.path().join("pose_detection.tflite"), &data).unwrap();
        std::fs::copy(
            dir.join("pose_landmark_full.tflite"),
            tmp.path().join("pose_landmark_full.tflite"),
        )
        .unwrap();
        let err = BlazePose::load(tmp.path()).unwrap_err();
        println!("{what}: {err}");
        let CameraError::Model { path, source } = &err else {
            panic!("{what}: {err}")
        };
        assert!(path.ends_with("pose_detection.tflite"));
        match what {
            "empty" | "text" => {
                assert!(matches!(source, TfliteError::NotTflite), "{what}: {source}")
            }
            _ => assert!(
                matches!(source, TfliteError::Flatbuffer(_) | TfliteError::Invalid(_)),
                "{what}: {source}"
            ),
        }
    }
    let missing = BlazePose::load(&tmp.path().join("nowhere")).unwrap_err();
    println!("missing: {missing}");
    assert!(matches!(
        missing,
        CameraError::Model {
            source: TfliteError::Io { .. },
            ..
        }
    ));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    /// Random bytes (with and without the identifier) never panic the decoder.
    #[test]
    fn random_bytes_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..2048), tag in any::<bool>()) {
        if tag && bytes.len() >= 8 {
            bytes[4..8].copy_from_slice(b"TFL3");
        }
        if let Ok(graph) = tflite::schema::decode(&bytes) {
            let _ = tflite::Interpreter::new(graph);
        }
    }

    /// The one-operator model with random byte flips never panics the decoder.
    #[test]
    fn mutated_small_model_never_panics(flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8), code in 0i32..130) {
        let mut bytes = one_op_model(code);
        for (i, v) in flips {
            let k = i.index(bytes.len());
            bytes[k] = v;
        }
        if let Ok(graph) = tflite::schema::decode(&bytes) {
            let _ = tflite::Interpreter::new(graph);
        }
    }
}

/// The real detector with random byte flips: decode and load never panic.
#[test]
fn mutated_real_model_never_panics() {
    let Some(dir) = camera_support::model_dir() else {
        return;
    };
    let original = std::fs::read(dir.join("pose_detection.tflite")).unwrap();
    // The flatbuffer's tables and vectors sit outside the big weight buffers; flip bytes
    // everywhere, but mostly in the first and last 64 KiB where the structure is.
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: 24,
        ..ProptestConfig::default()
    });
    let n = original.len();
    let strategy = proptest::collection::vec(
        (0usize..3, any::<prop::sample::Index>(), any::<u8>()),
        1..16,
    );
    runner
        .run(&strategy, |flips| {
            let mut bytes = original.clone();
            for (region, i, v) in flips {
                let k = match region {
                    0 => i.index(65536.min(n)),
                    1 => n - 1 - i.index(65536.min(n)),
                    _ => i.index(n),
                };
                bytes[k] = v;
            }
            if let Ok(graph) = tflite::schema::decode(&bytes) {
                let _ = tflite::Interpreter::new(graph);
            }
            Ok(())
        })
        .unwrap();
}

fn intrinsics(w: u32, h: u32) -> Intrinsics {
    Intrinsics {
        width: w,
        height: h,
        fx: 300.0,
        fy: 300.0,
        cx: f64::from(w) / 2.0,
        cy: f64::from(h) / 2.0,
    }
}

#[test]
fn bad_depth_images_are_typed_errors() {
    let empty = DepthImage::from_millimetres(0, 0, &[]).unwrap_err();
    let zero = DepthImage::from_millimetres(4, 3, &[0; 12]).unwrap_err();
    let nan = DepthImage::from_metres(2, 2, &[f32::NAN; 4]).unwrap_err();
    let short = DepthImage::from_millimetres(4, 3, &[1000; 5]).unwrap_err();
    for e in [&empty, &zero, &nan, &short] {
        println!("{e}");
        assert!(matches!(e, CameraError::Depth(_)), "{e}");
    }
    assert!(zero.to_string().contains("all zero"));
    // A raw frame whose depth bytes do not fit its size.
    let raw = ImageData::Raw {
        encoding: PixelEncoding::Depth16Mm,
        width: 4,
        height: 3,
        data: Bytes(vec![0; 7]),
    };
    let e = same_edge::camera::frame::depth(&raw, &Default::default()).unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::Depth(_)));
    // JPEG and references are refused by name.
    let jpeg = ImageData::Compressed {
        format: same_schemas::ImageFormat::Jpeg,
        data: Bytes(vec![1, 2, 3]),
    };
    let e = same_edge::camera::frame::colour(&jpeg, &Default::default()).unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::Unsupported(_)) && e.to_string().contains("JPEG"));
}

#[test]
fn sizes_and_intrinsics_are_checked() {
    let Some(dir) = camera_support::model_dir() else {
        return;
    };
    let observer = Observer::load(&dir).unwrap();
    let rgb = RgbImage::new(64, 48, vec![128; 64 * 48 * 3]).unwrap();
    let depth = DepthImage::from_millimetres(64, 48, &[1500; 64 * 48]).unwrap();
    let small = DepthImage::from_millimetres(32, 24, &[1500; 32 * 24]).unwrap();
    let e = observer
        .observe_images(&rgb, &small, &intrinsics(64, 48), false, envelope())
        .unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::SizeMismatch(_)) && e.to_string().contains("depth 32x24"));
    let e = observer
        .observe_images(&rgb, &depth, &intrinsics(640, 480), false, envelope())
        .unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::SizeMismatch(_)));
    let mut k = intrinsics(64, 48);
    k.fx = 0.0;
    let e = observer
        .observe_images(&rgb, &depth, &k, false, envelope())
        .unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::Intrinsics(_)) && e.to_string().contains("fx"));
    let mut k = intrinsics(64, 48);
    k.cx = 100.0;
    let e = observer
        .observe_images(&rgb, &depth, &k, false, envelope())
        .unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::Intrinsics(_)) && e.to_string().contains("cx"));
    // A grey image has no person.
    let e = observer
        .observe_images(&rgb, &depth, &intrinsics(64, 48), false, envelope())
        .unwrap_err();
    println!("{e}");
    assert!(matches!(e, CameraError::NoPerson(_)));
}
