//! Random bytes and random JSON fed to every decoder: none panics, and every rejection names
//! a field and turns into a valid `ErrorReport`.

use proptest::prelude::*;
use same_schemas::cdr;
use same_schemas::{
    AnyMessage, DecodeError, Envelope, ErrorReport, MessageKind, Validate, codec, examples,
};
use serde_json::Value;

fn kind_strategy() -> impl Strategy<Value = MessageKind> {
    prop::sample::select(MessageKind::ALL.to_vec())
}

/// Every path to a leaf of a JSON value, as (segments, leaf).
fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                path.push(k.clone());
                leaves(child, path, out);
                path.pop();
            }
        }
        Value::Array(items) => {
            for (i, child) in items.iter().enumerate() {
                path.push(format!("[{i}]"));
                leaves(child, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn set_at(v: &mut Value, path: &[String], new: Value) {
    let mut cur = v;
    for seg in path {
        cur = if let Some(i) = seg.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
            &mut cur[i.parse::<usize>().expect("index")]
        } else {
            &mut cur[seg.as_str()]
        };
    }
    *cur = new;
}

fn json_leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        (-1e12f64..1e12).prop_map(Value::from),
        Just(Value::from(1e300)),
        Just(Value::from(-1.5)),
        ".{0,12}".prop_map(Value::String),
        Just(Value::String("*/$".into())),
        Just(Value::Array(vec![])),
    ]
}

fn report_for(err: &DecodeError) -> ErrorReport {
    let env = Envelope::new(examples::route(), examples::producer());
    let report = ErrorReport::from_decode(env, Some("same/v1/a/b/c/target".into()), None, err);
    report.validate().expect("an error report is always valid");
    report
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_bytes_never_panic(kind in kind_strategy(), bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        if let Err(e) = AnyMessage::decode(kind, &bytes) {
            let report = report_for(&e);
            prop_assert!(report.field.is_some());
        }
    }

    #[test]
    fn random_json_never_panics(kind in kind_strategy(), text in "\\{(\"[a-z_]{1,12}\": ?(null|[0-9]{1,4}|\"[a-z]{0,6}\"|\\[\\]|\\{\\}), ?){0,6}\\}") {
        if let Err(e) = AnyMessage::decode(kind, text.as_bytes()) {
            prop_assert!(!report_for(&e).text.is_empty());
        }
    }

    /// One leaf of a valid message replaced by a random value: either it is still valid, or
    /// the error names a field under the same top-level field as the mutation.
    #[test]
    fn mutated_messages_name_the_field(kind in kind_strategy(), pick in any::<prop::sample::Index>(), leaf in json_leaf()) {
        let message = examples::example(kind, &examples::route());
        let mut value = serde_json::to_value(&message).expect("serializes");
        let mut all = Vec::new();
        leaves(&value, &mut Vec::new(), &mut all);
        let path = pick.get(&all).clone();
        set_at(&mut value, &path, leaf);
        let bytes = serde_json::to_vec(&value).expect("serializes");
        match AnyMessage::decode(kind, &bytes) {
            Ok(decoded) => prop_assert!(decoded.encode().is_ok()),
            Err(e) => {
                let field = report_for(&e).field.expect("field named");
                let top = path[0].as_str();
                prop_assert!(
                    field == top || field.starts_with(&format!("{top}.")) || field.starts_with(&format!("{top}[")),
                    "mutating {path:?} reported field {field:?}: {e}"
                );
            }
        }
    }

    #[test]
    fn cdr_decoders_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = cdr::decode::<cdr::PoseArray>(&bytes);
        let _ = cdr::decode::<cdr::Image>(&bytes);
        let _ = cdr::decode::<cdr::CameraInfo>(&bytes);
    }

    /// Any three ROS camera messages, including inconsistent ones, make a valid frame or a
    /// typed error; never a panic.
    #[test]
    fn ros_camera_frames_validate_or_are_refused(
        enc in prop::sample::select(vec!["rgb8", "bgr8", "mono8", "16UC1", "32FC1", "yuv422", ""]),
        denc in prop::sample::select(vec!["16UC1", "32FC1", "rgb8", "mono16"]),
        w in 0u32..6, h in 0u32..6, iw in 0u32..6, ih in 0u32..6,
        pad in 0u32..5, big in 0u8..2, fx in -10.0f64..1000.0,
        cut in 0usize..3,
    ) {
        let image = |encoding: &str, bpp: u32| {
            let step = w * bpp + pad;
            let mut data = vec![7u8; (step * h) as usize];
            data.truncate(data.len().saturating_sub(cut));
            cdr::Image { width: w, height: h, encoding: encoding.into(), is_bigendian: big, step, data, ..cdr::Image::default() }
        };
        let color = image(enc, 3);
        let depth = image(denc, 2);
        let info = cdr::CameraInfo {
            width: iw, height: ih,
            k: [fx, 0.0, f64::from(iw) / 2.0, 0.0, fx, f64::from(ih) / 2.0, 0.0, 0.0, 1.0],
            ..cdr::CameraInfo::default()
        };
        let envelope = Envelope::new(examples::route(), examples::producer());
        if let Ok(frame) = same_schemas::ros_camera::camera_frame(envelope, &color, &depth, &info, true) {
            prop_assert!(frame.validate().is_ok(), "{:?}", frame.validate());
        }
    }

    #[test]
    fn peek_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        let _ = codec::peek_message_id(&bytes);
    }
}
