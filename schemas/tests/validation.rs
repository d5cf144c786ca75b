//! Each rule of `validate()` rejects with a typed error that names the field.

use same_schemas::{AnyMessage, MessageKind, Validate, Violation, examples, vocab};

fn example(kind: MessageKind) -> AnyMessage {
    examples::example(kind, &examples::route())
}

fn field_of(m: &AnyMessage) -> (String, Violation) {
    let bytes = serde_json::to_vec(m).expect("serializes");
    match AnyMessage::decode(m.kind(), &bytes) {
        Err(same_schemas::DecodeError::Invalid { error, .. }) => (error.field(), error.violation),
        other => panic!("expected an invalid message, got {other:?}"),
    }
}

#[test]
fn non_finite_numbers_are_rejected_with_their_field() {
    let AnyMessage::ProbeInit(mut p) = example(MessageKind::ProbeInit) else {
        unreachable!()
    };
    p.targets[0].candidates[1].contact[2] = f64::NAN;
    // NaN cannot even be written as JSON; validate() catches it before encoding.
    let err = p.validate().expect_err("NaN rejected");
    assert_eq!(err.field(), "targets[0].candidates[1].contact[2]");
    assert_eq!(err.violation, Violation::NonFinite);
}

#[test]
fn inconsistent_mesh_indices_are_rejected() {
    let AnyMessage::Anatomy(mut a) = example(MessageKind::Anatomy) else {
        unreachable!()
    };
    a.organs[0].mesh.as_mut().expect("mesh").triangles[2][1] = 99;
    let (field, v) = field_of(&AnyMessage::from(*a));
    assert_eq!(field, "organs[0].mesh.triangles[2][1]");
    assert!(matches!(
        v,
        Violation::IndexOutOfBounds { index: 99, len: 4 }
    ));
}

#[test]
fn unknown_organs_fail_to_decode_with_the_field() {
    let mut v = serde_json::to_value(example(MessageKind::Target)).expect("serializes");
    v["primary"]["organ"] = "appendix_of_doom".into();
    let err = AnyMessage::decode(MessageKind::Target, &serde_json::to_vec(&v).expect("json"))
        .expect_err("unknown organ");
    assert_eq!(err.field(), "primary.organ");
    assert!(err.to_string().contains("unknown organ key"), "{err}");
}

#[test]
fn locations_must_belong_to_their_organ() {
    let AnyMessage::Target(mut t) = example(MessageKind::Target) else {
        unreachable!()
    };
    t.primary.locations[0].location = "renal_hilum".parse().expect("bare key");
    let (field, v) = field_of(&AnyMessage::from(*t));
    assert_eq!(field, "primary.locations[0].location");
    assert!(matches!(v, Violation::UnknownLocation { .. }));
}

#[test]
fn centroid_is_an_alias_of_whole() {
    let loc: same_schemas::LocationKey = serde_json::from_str("\"centroid\"").expect("alias");
    assert!(loc.is_whole());
    assert_eq!(serde_json::to_string(&loc).expect("json"), "\"whole\"");
}

#[test]
fn oversize_texts_and_arrays_are_rejected() {
    let AnyMessage::Complaint(mut c) = example(MessageKind::Complaint) else {
        unreachable!()
    };
    c.text = "a".repeat(100_000);
    let (field, v) = field_of(&AnyMessage::from(*c));
    assert_eq!(field, "text");
    assert!(matches!(v, Violation::TooLong { .. }));

    let AnyMessage::Status(mut s) = example(MessageKind::Status) else {
        unreachable!()
    };
    s.warnings = vec!["w".into(); 1000];
    assert_eq!(field_of(&AnyMessage::from(*s)).0, "warnings");
}

#[test]
fn out_of_range_values_are_rejected() {
    let AnyMessage::Target(mut t) = example(MessageKind::Target) else {
        unreachable!()
    };
    t.primary.confidence = 1.5;
    let (field, v) = field_of(&AnyMessage::from(*t));
    assert_eq!(field, "primary.confidence");
    assert!(matches!(v, Violation::OutOfRange { .. }));

    let AnyMessage::ProbeInit(mut p) = example(MessageKind::ProbeInit) else {
        unreachable!()
    };
    p.targets[0].candidates[0].pose.orientation.w = 0.5;
    assert_eq!(
        field_of(&AnyMessage::from(*p)).0,
        "targets[0].candidates[0].pose.orientation"
    );
}

#[test]
fn schema_version_is_checked() {
    let AnyMessage::Command(mut c) = example(MessageKind::Command) else {
        unreachable!()
    };
    c.schema_version = 7;
    let (field, v) = field_of(&AnyMessage::from(*c));
    assert_eq!(field, "schema_version");
    assert!(matches!(
        v,
        Violation::SchemaVersion {
            found: 7,
            supported: 1
        }
    ));
}

#[test]
fn the_label_table_maps_every_dataset() {
    use vocab::{LabelSource, organ_for_label};
    assert_eq!(
        organ_for_label(LabelSource::Icrp, "right_kidney")[0].as_str(),
        "kidney_right"
    );
    assert_eq!(
        organ_for_label(LabelSource::TotalSegmentator, "lung_middle_lobe_right")[0].as_str(),
        "lung_right"
    );
    assert_eq!(
        organ_for_label(LabelSource::Hubmap, "VH_M_Liver.glb")[0].as_str(),
        "liver"
    );
    let lung: Vec<_> = organ_for_label(LabelSource::Paper, "lung")
        .iter()
        .map(|o| o.as_str())
        .collect();
    assert_eq!(lung, ["lung_left", "lung_right"]);
    assert!(organ_for_label(LabelSource::Icrp, "femur").is_empty());
    assert_eq!(vocab::organs().len(), 63);
}
