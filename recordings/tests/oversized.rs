//! A payload past its kind's length limit is recorded as it came, on its key's undecoded
//! channel, refused as too large before any parse: the recorder records everything.

mod common;

use common::*;
use same_recordings::*;
use same_schemas::{DecodeError, MessageKind, limits};

#[test]
fn an_oversized_payload_is_recorded_undecoded_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("rec.mcap");
    let mut w =
        RecordingWriter::create(&path, &metadata(), WriterOptions::default()).expect("create");
    let max = limits::max_payload_bytes(MessageKind::Complaint);
    // Valid JSON up to the limit and past it: a parse would accept the shape of the start.
    let mut payload = b"{\"text\":\"".to_vec();
    payload.resize(max + 1, b'a');
    let k = key("s1", MessageKind::Complaint).to_string();
    match w.write_received(&k, &payload, 1).expect("write") {
        Received::Undecoded(Undecoded::Payload(DecodeError::TooLarge { len, max: m, .. })) => {
            assert_eq!((len, m), (max + 1, max));
        }
        other => panic!("not refused as too large: {other:?}"),
    }
    w.finish().expect("finish");
    let messages = RecordingReader::open(&path)
        .expect("open")
        .messages()
        .expect("messages");
    assert_eq!(messages.len(), 1);
    assert_eq!(messages[0].channel, ChannelKind::Undecoded);
    assert_eq!(messages[0].kind(), Some(MessageKind::Complaint));
    assert!(messages[0].payload == payload, "recorded byte for byte");
    assert!(matches!(
        messages[0].decode(),
        Err(DecodeError::TooLarge { .. })
    ));
}
