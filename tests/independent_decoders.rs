//! SAMe's wire formats read back by independent implementations: ROS 2 CDR by the Python
//! `rosbags` package, MCAP by the Python `mcap` package, and the Foxglove scene messages of a
//! demo recording checked against Foxglove's published JSON Schemas
//! (`recordings/tests/data/foxglove/`) by the Python `jsonschema` package, all from the venv
//! that `.ci/run` makes (`SAME_PYTHON`). In CI the venv is required; elsewhere the test says
//! it is skipped.

mod demo_session;
mod support;

use std::path::Path;

use same_recordings::{RecordingMetadata, RecordingReader, RecordingWriter, WriterOptions};
use same_schemas::cdr::{self, Header, PoseArray, Time};
use same_schemas::{MessageKey, examples};
use support::{python, run_script};

#[test]
fn rosbags_decodes_our_pose_array() {
    let Some(python) = python() else { return };
    let route = examples::route();
    let same_schemas::AnyMessage::ProbeInit(init) =
        examples::example(same_schemas::MessageKind::ProbeInit, &route)
    else {
        unreachable!()
    };
    let poses: Vec<cdr::Pose> = init.targets[0]
        .candidates
        .iter()
        .map(|c| cdr::Pose::from(&c.pose))
        .collect();
    let msg = PoseArray {
        header: Header {
            stamp: Time::from_ns(1_765_000_000_123_456_789),
            frame_id: "robot_base".into(),
        },
        poses,
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("poses.cdr");
    std::fs::write(&file, cdr::encode(&msg).expect("encode")).expect("write");
    let v = run_script(
        &python,
        "cdr_decode.py",
        &["geometry_msgs/msg/PoseArray".as_ref(), file.as_os_str()],
    );
    assert_eq!(v["header"]["frame_id"], "robot_base");
    assert_eq!(v["header"]["stamp"]["sec"], 1_765_000_000);
    assert_eq!(v["header"]["stamp"]["nanosec"], 123_456_789);
    let got = v["poses"].as_array().expect("poses");
    assert_eq!(got.len(), msg.poses.len());
    for (g, p) in got.iter().zip(&msg.poses) {
        assert_eq!(g["position"]["x"].as_f64(), Some(p.position.x));
        assert_eq!(g["position"]["z"].as_f64(), Some(p.position.z));
        assert_eq!(g["orientation"]["x"].as_f64(), Some(p.orientation.x));
        assert_eq!(g["orientation"]["w"].as_f64(), Some(p.orientation.w));
    }
}

#[test]
fn the_mcap_package_reads_our_recording() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("rec.mcap");
    let metadata = RecordingMetadata {
        same_version: env!("CARGO_PKG_VERSION").into(),
        host: "test-host".into(),
        assets: Vec::new(),
        config: Default::default(),
    };
    let mut writer =
        RecordingWriter::create(&path, &metadata, WriterOptions::default()).expect("create");
    let route = examples::route();
    let all = examples::all(&route);
    for (i, m) in all.iter().enumerate() {
        writer
            .write(
                &MessageKey::for_route(&route, m.kind()),
                m,
                1_000 + i as u64,
            )
            .expect("write");
    }
    writer.finish().expect("finish");
    let v = run_script(&python, "mcap_summary.py", &[path.as_os_str()]);
    assert_eq!(v["messages"], all.len());
    assert_eq!(v["topics"]["same/v1/site-a/bed-1/sess-0001/probe_init"], 1);
    assert_eq!(v["encodings"], serde_json::json!(["json"]));
    let schemas = v["schemas"].as_array().expect("schemas");
    assert!(
        schemas.contains(&serde_json::json!([
            "same.ProbeInitialization",
            "jsonschema"
        ])),
        "{schemas:?}"
    );
    assert!(
        v["metadata"]
            .as_array()
            .expect("metadata")
            .contains(&serde_json::json!("same.recording"))
    );
}

#[test]
fn a_demo_recording_reads_back_and_its_scenes_validate_against_the_foxglove_schemas() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let file = demo_session::recording(dir.path());
    let ours = RecordingReader::open(&file).expect("recording").summary();

    let v = run_script(&python, "mcap_summary.py", &[file.as_os_str()]);
    assert_eq!(v["messages"].as_u64(), Some(ours.messages));
    let schemas = v["schemas"].as_array().expect("schemas");
    for name in ["foxglove.SceneUpdate", "foxglove.FrameTransform"] {
        assert!(
            schemas.contains(&serde_json::json!([name, "jsonschema"])),
            "{name} channel: {schemas:?}"
        );
    }

    let published = Path::new(env!("CARGO_MANIFEST_DIR")).join("../recordings/tests/data/foxglove");
    let v = run_script(
        &python,
        "foxglove_validate.py",
        &[file.as_os_str(), published.as_os_str()],
    );
    assert_eq!(v["errors"], serde_json::json!([]), "{v}");
    let scenes = v["validated"]["foxglove.SceneUpdate"].as_u64().unwrap_or(0);
    let transforms = v["validated"]["foxglove.FrameTransform"]
        .as_u64()
        .unwrap_or(0);
    // Per target: the anatomy's frame transform; a scene of the skin, the organs (once: the
    // same geometry is not sent again) and the probe targets.
    assert_eq!(transforms, 2, "{v}");
    assert!(scenes >= 3, "{v}");

    // Small: the meshes are decimated.
    let largest = RecordingReader::open(&file)
        .expect("recording")
        .messages()
        .expect("messages")
        .iter()
        .filter(|m| m.topic == same_recordings::scene::SCENE_TOPIC)
        .map(|m| m.payload.len())
        .max()
        .expect("scene messages");
    assert!(
        largest < 1024 * 1024,
        "largest scene message {largest} bytes"
    );
}
