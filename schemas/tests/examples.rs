//! Every example message validates, round-trips through JSON, and keeps its content digest.

use same_schemas::{AnyMessage, MessageKind, codec, examples};

#[test]
fn every_example_validates_and_round_trips() {
    for message in examples::all(&examples::route()) {
        let kind = message.kind();
        let bytes = message.encode().unwrap_or_else(|e| panic!("{kind}: {e}"));
        let back = AnyMessage::decode(kind, &bytes).unwrap_or_else(|e| panic!("{kind}: {e}"));
        assert_eq!(back, message, "{kind} changed in a round trip");
        assert_eq!(
            back.encode().expect("re-encodes"),
            bytes,
            "{kind} is not byte-stable"
        );
    }
}

#[test]
fn content_digest_ignores_the_envelope() {
    let route = examples::route();
    let a = examples::example(MessageKind::ProbeInit, &route);
    let mut b = a.clone();
    b.envelope_mut().publish_time_ns += 12345;
    b.envelope_mut().latencies.clear();
    assert_eq!(codec::content_digest(&a), codec::content_digest(&b));
    let AnyMessage::ProbeInit(mut p) = b else {
        unreachable!()
    };
    p.targets[0].p_tar[0] += 1e-9;
    assert_ne!(
        codec::content_digest(&a),
        codec::content_digest(&AnyMessage::from(*p))
    );
}

#[test]
fn a_decoded_kind_must_match_the_payload() {
    let route = examples::route();
    let bytes = examples::example(MessageKind::Complaint, &route)
        .encode()
        .expect("encodes");
    let err =
        AnyMessage::decode(MessageKind::Target, &bytes).expect_err("a complaint is not a target");
    assert!(err.to_string().contains("target"), "{err}");
}
