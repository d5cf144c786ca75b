//! Foxglove scenes of an anatomy and its probe initialization, written into a recording.

mod common;

use std::io::Cursor;

use common::*;
use same_recordings::foxglove::{FoxgloveSchema, FrameTransform, SceneUpdate};
use same_recordings::scene::{SCENE_TOPIC, TRANSFORM_TOPIC, organ_color};
use same_recordings::*;
use same_schemas::OrganKey;
use serde_json::Value;

const T0: u64 = 1_700_000_000_123_456_789;

#[test]
fn scene_holds_skin_organs_bones_and_probe_targets() {
    let mut anatomy = anatomy(envelope("s1", 5, T0));
    // A second organ without a mesh: it is drawn as a centroid marker.
    let mut gallbladder = anatomy.organs[0].clone();
    gallbladder.organ = OrganKey::new("gallbladder").unwrap();
    gallbladder.mesh = None;
    gallbladder.landmarks.truncate(1);
    anatomy.organs.push(gallbladder);
    let probe = probe_init(envelope("s1", 6, T0));
    let skin = tetra([0.0, 0.0, 0.8], 0.5);
    let scene = anatomy_scene(
        &anatomy,
        std::slice::from_ref(&probe),
        Some(&skin),
        &SceneOptions::default(),
    );
    let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "skin",
            "organ/liver",
            "organ/gallbladder",
            "bone/rib_cage",
            "probe_init/liver/porta_hepatis"
        ]
    );
    for e in &scene.entities {
        assert_eq!(e.frame_id, "world");
        assert_eq!(
            (e.timestamp.sec, e.timestamp.nsec),
            (1_700_000_000, 123_456_789)
        );
    }
    let liver = &scene.entities[1];
    assert_eq!(liver.triangles[0].indices.len(), 12);
    assert_eq!(
        liver.triangles[0].color,
        organ_color(OrganKey::new("liver").unwrap())
    );
    assert_eq!(
        scene.entities[2].spheres.len(),
        1,
        "an organ without a mesh is a centroid marker"
    );
    let target = &scene.entities[4];
    assert_eq!(target.arrows.len(), 2);
    assert_eq!(target.spheres.len(), 2, "p_tar and the search region");
    // The best probe arrow ends at the contact, pointing down into the patient.
    let a = &target.arrows[0];
    let length = a.shaft_length + a.head_length;
    assert!((a.pose.position.z - (1.13 + length)).abs() < 1e-9);

    let tf = body_frame(&anatomy);
    assert_eq!(
        (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
        ("world", "body")
    );
    assert_eq!(tf.translation.z, 1.0);
}

#[test]
fn decimation_caps_the_organ_meshes() {
    let mut anatomy = anatomy(envelope("s1", 5, T0));
    let options = SceneOptions {
        max_triangles_per_organ: 2,
        ..SceneOptions::default()
    };
    anatomy.bones.clear();
    let scene = anatomy_scene(&anatomy, &[], None, &options);
    assert_eq!(scene.entities[0].triangles[0].indices.len(), 6);
}

#[test]
fn scenes_are_recorded_with_foxglove_schemas() {
    let anatomy = anatomy(envelope("s1", 5, T0));
    let probe = probe_init(envelope("s1", 6, T0));
    let write = || {
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &metadata(),
            WriterOptions::default(),
        )
        .unwrap();
        let scene = anatomy_scene(
            &anatomy,
            std::slice::from_ref(&probe),
            None,
            &SceneOptions::default(),
        );
        w.write_foxglove(TRANSFORM_TOPIC, &body_frame(&anatomy), T0)
            .unwrap();
        w.write_foxglove(SCENE_TOPIC, &scene, T0).unwrap();
        w.finish().unwrap().into_inner()
    };
    let bytes = write();
    assert_eq!(bytes, write(), "scenes are deterministic");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut schemas: Vec<(String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            assert_eq!(c.message_encoding, "json");
            (c.topic.clone(), s.name.clone(), s.encoding.clone())
        })
        .collect();
    schemas.sort();
    assert_eq!(
        schemas,
        [
            (
                SCENE_TOPIC.to_owned(),
                "foxglove.SceneUpdate".to_owned(),
                "jsonschema".to_owned()
            ),
            (
                TRANSFORM_TOPIC.to_owned(),
                "foxglove.FrameTransform".to_owned(),
                "jsonschema".to_owned()
            ),
        ]
    );
    let scene_schema = summary
        .schemas
        .values()
        .find(|s| s.name == SceneUpdate::NAME)
        .unwrap();
    assert_eq!(&*scene_schema.data, SceneUpdate::schema_text().as_bytes());
    let tf_schema: Value = serde_json::from_slice(
        &summary
            .schemas
            .values()
            .find(|s| s.name == FrameTransform::NAME)
            .unwrap()
            .data,
    )
    .unwrap();
    assert_eq!(tf_schema["title"], "foxglove.FrameTransform");

    let messages = RecordingReader::from_bytes(bytes)
        .unwrap()
        .messages()
        .unwrap();
    let scene = messages.iter().find(|m| m.topic == SCENE_TOPIC).unwrap();
    assert_eq!(
        scene.channel,
        ChannelKind::Other("foxglove.SceneUpdate".into())
    );
    assert!(scene.decode().is_err(), "not a SAMe message");
    let json: Value = serde_json::from_slice(&scene.payload).unwrap();
    let entity = &json["entities"][0];
    for field in [
        "timestamp",
        "frame_id",
        "id",
        "lifetime",
        "frame_locked",
        "metadata",
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ] {
        assert!(entity.get(field).is_some(), "missing {field}");
    }
    for field in ["pose", "points", "color", "colors", "indices"] {
        assert!(
            entity["triangles"][0].get(field).is_some(),
            "missing triangles.{field}"
        );
    }
}

#[test]
fn the_scene_recorder_sends_each_mesh_once_per_file() {
    use same_schemas::MessageKind;
    let mut scenes = SceneRecorder::new(SceneOptions::default());
    let file = std::path::Path::new("rec-s1-0000.mcap");
    let anatomy = message(MessageKind::Anatomy, "s1", 5, T0);
    let first = scenes.scene_of(file, &anatomy);
    assert!(matches!(first[0], SceneMessage::Transform(_)));
    let SceneMessage::Update(update) = &first[1] else {
        panic!("organs: {first:?}")
    };
    assert!(update.entities.iter().any(|e| e.id == "organ/liver"));
    // The same geometry again, later: only the body frame, no mesh.
    let again = scenes.scene_of(file, &message(MessageKind::Anatomy, "s1", 6, T0 + 1));
    assert_eq!(again.len(), 1);
    assert!(matches!(again[0], SceneMessage::Transform(_)));
    // A new file of the session starts with no entity: the meshes are sent again.
    let next = scenes.scene_of(
        std::path::Path::new("rec-s1-0001.mcap"),
        &message(MessageKind::Anatomy, "s1", 7, T0 + 2),
    );
    assert_eq!(next.len(), 2);
    // Probe initializations add their targets; other kinds add nothing.
    let probe = scenes.scene_of(file, &message(MessageKind::ProbeInit, "s1", 8, T0));
    assert_eq!(probe.len(), 1);
    assert!(
        scenes
            .scene_of(file, &message(MessageKind::Complaint, "s1", 9, T0))
            .is_empty()
    );
}
