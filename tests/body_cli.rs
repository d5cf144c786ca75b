//! `same synth` and `same fit` end to end: a synthetic frame written to files, fitted from
//! its observation file and from a skin mesh file, and bad inputs refused with a message
//! naming what was wrong. All data synthetic.

use std::path::Path;
use std::process::Command;

use same_schemas::{BodyObservation, BodyState, CameraFrame, Intrinsics, Validate};

fn same() -> Command {
    Command::new(env!("CARGO_BIN_EXE_same"))
}

fn read<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json")
}

/// Writes a synthetic frame with `same synth`, fits it with `same fit --observation`, checks
/// the fitted joints against the truth, and returns the fitted body and the temp dir.
fn synth_and_fit() -> (tempfile::TempDir, BodyState) {
    let dir = tempfile::tempdir().expect("tempdir");
    let frame_dir = dir.path().join("frame");
    let out = same()
        .args([
            "synth", "--sex", "male", "--height", "1.8", "--bmi", "24", "--seed", "3", "--out",
        ])
        .arg(&frame_dir)
        .output()
        .expect("run same synth");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("synthetic"));
    for f in ["depth.png", "rgb.png", "mask.png"] {
        assert!(frame_dir.join(f).is_file(), "{f}");
    }
    let obs: BodyObservation = read(&frame_dir.join("observation.json"));
    obs.validate().expect("valid observation");
    assert!(obs.synthetic);
    let camera: CameraFrame = read(&frame_dir.join("camera_frame.json"));
    camera.validate().expect("valid camera frame");
    let intrinsics: Intrinsics = read(&frame_dir.join("intrinsics.json"));
    assert_eq!(intrinsics, camera.intrinsics);
    assert_eq!(
        obs.camera_message.as_ref(),
        Some(&camera.envelope.message_id)
    );

    let body_path = dir.path().join("body.json");
    let out = same()
        .arg("fit")
        .arg("--observation")
        .arg(frame_dir.join("observation.json"))
        .arg("--out")
        .arg(&body_path)
        .output()
        .expect("run same fit");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let body: BodyState = read(&body_path);
    body.validate().expect("valid body state");
    assert!(body.synthetic);
    assert_eq!(
        body.observation_message.as_ref(),
        Some(&obs.envelope.message_id)
    );
    // The fitted hips are within 2 cm of the true ones (`truth.json`, `camera`).
    let truth: serde_json::Value = read(&frame_dir.join("truth.json"));
    for name in ["upperleg01.L", "upperleg01.R", "spine03"] {
        let t = truth["joints"]
            .as_array()
            .expect("joints")
            .iter()
            .find(|j| j["name"] == name)
            .expect("joint");
        let fitted = body
            .posed_rig
            .joints
            .iter()
            .find(|j| j.name == name)
            .expect("fitted joint");
        let d: f64 = (0..3)
            .map(|i| (fitted.head[i] - t["head"][i].as_f64().expect("number")).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d < 0.02, "{name}: {d} m");
    }

    (dir, body)
}

/// Writes the fitted skin as an OBJ file in millimetres.
fn write_skin_obj_mm(dir: &Path, body: &BodyState) -> std::path::PathBuf {
    let mut obj = String::new();
    for v in &body.skin.vertices {
        obj += &format!("v {} {} {}\n", v[0] * 1000.0, v[1] * 1000.0, v[2] * 1000.0);
    }
    for t in &body.skin.triangles {
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let mesh = dir.join("skin_mm.obj");
    std::fs::write(&mesh, obj).expect("write obj");
    mesh
}

#[test]
fn synth_then_fit_recovers_the_body() {
    synth_and_fit();
}

#[test]
fn a_skin_given_in_mm_as_metres_is_refused() {
    // The fitted skin, written as an OBJ in millimetres and read as metres, is refused as
    // wrongly scaled.
    let (dir, body) = synth_and_fit();
    let mesh = write_skin_obj_mm(dir.path(), &body);
    let wrong = same()
        .arg("fit")
        .arg("--skin")
        .arg(&mesh)
        .arg("--out")
        .arg(dir.path().join("wrong.json"))
        .output()
        .expect("run same fit");
    assert!(!wrong.status.success());
    let stderr = String::from_utf8_lossy(&wrong.stderr);
    assert!(stderr.contains("wrongly scaled"), "{stderr}");
}

/// A bare skin mesh, no keypoints: the fit finds the supine, camera-frame body's orientation
/// by itself (principal-axis starts).
#[test]
fn the_fitted_skin_fits_back_from_a_mesh_in_mm() {
    // The fitted skin, written as an OBJ in millimetres, fits back with --units mm.
    let (dir, body) = synth_and_fit();
    let mesh = write_skin_obj_mm(dir.path(), &body);
    let out = same()
        .arg("fit")
        .arg("--skin")
        .arg(&mesh)
        .args(["--units", "mm", "--json", "--out"])
        .arg(dir.path().join("skin_body.json"))
        .output()
        .expect("run same fit");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let quality: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert!(
        quality["skin_rmse_m"].as_f64().expect("rmse") < 0.02,
        "{quality}"
    );
}

#[test]
fn fit_refuses_bad_observations_by_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    let example = same()
        .args(["schema", "--kind", "observation", "--example"])
        .output()
        .expect("run same schema");
    assert!(example.status.success());
    let mut value: serde_json::Value = serde_json::from_slice(&example.stdout).expect("json");
    // Keep two keypoints only: too few for a fit.
    value["skin"] = serde_json::Value::Null;
    let kps = value["keypoints_3d"].as_array_mut().expect("keypoints");
    kps.truncate(2);
    let path = dir.path().join("few.json");
    std::fs::write(&path, serde_json::to_vec(&value).expect("json")).expect("write");
    let out = same()
        .arg("fit")
        .arg("--observation")
        .arg(&path)
        .arg("--out")
        .arg(dir.path().join("body.json"))
        .output()
        .expect("run same fit");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("usable keypoints"), "{stderr}");
}
