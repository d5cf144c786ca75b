//! JSON encoding and decoding of messages, with validation on both sides.
//!
//! `decode` never panics: any byte string either yields a valid message or a
//! [`DecodeError`] that names the failing field. It checks the payload's length against its
//! kind's limit ([`limits::max_payload_bytes`]) before it parses anything, and `encode`
//! refuses to produce a payload past it, so no valid message is longer.

use crate::error::{DecodeError, ValidationError, Violation};
use crate::ids::MessageId;
use crate::kind::MessageKind;
use crate::limits;
use crate::message::Message;

/// Validates a message and encodes it as JSON, refusing a payload longer than its kind's
/// limit ([`limits::max_payload_bytes`]).
pub fn encode<M: Message>(message: &M) -> Result<Vec<u8>, ValidationError> {
    message.validate()?;
    let bytes =
        serde_json::to_vec(message).expect("messages serialize to JSON: all map keys are strings");
    let max = limits::max_payload_bytes(M::KIND);
    if bytes.len() > max {
        return Err(ValidationError::new(Violation::TooLong {
            len: bytes.len(),
            max,
        }));
    }
    Ok(bytes)
}

/// Refuses a payload of `len` bytes for a message of `kind` when it is longer than the
/// kind's limit. The bus calls it, through [`decode`], before it parses or queues anything.
pub fn check_length(kind: MessageKind, len: usize) -> Result<(), DecodeError> {
    let max = limits::max_payload_bytes(kind);
    if len > max {
        return Err(DecodeError::TooLarge {
            kind: kind.as_str(),
            len,
            max,
        });
    }
    Ok(())
}

/// Decodes a JSON payload into a message and validates it. The length is checked first
/// ([`check_length`]): a payload past its kind's limit is not parsed.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    check_length(M::KIND, bytes.len())?;
    let kind = M::KIND.as_str();
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let message: M =
        serde_path_to_error::deserialize(&mut de).map_err(|e| DecodeError::Malformed {
            kind,
            field: match e.path().to_string() {
                p if p == "." || p == "?" => "<root>".to_owned(),
                p => p,
            },
            message: e.inner().to_string(),
        })?;
    de.end().map_err(|e| DecodeError::Malformed {
        kind,
        field: "<root>".into(),
        message: e.to_string(),
    })?;
    message
        .validate()
        .map_err(|error| DecodeError::Invalid { kind, error })?;
    Ok(message)
}

/// Best effort: the `envelope.message_id` of a payload that may not decode, so that an error
/// report can name the offending message. A payload longer than [`limits::MAX_MESSAGE_BYTES`]
/// is not read; the rest is scanned without building a tree (fields other than the id are
/// skipped).
pub fn peek_message_id(bytes: &[u8]) -> Option<MessageId> {
    #[derive(serde::Deserialize)]
    struct Peek {
        envelope: PeekEnvelope,
    }
    #[derive(serde::Deserialize)]
    struct PeekEnvelope {
        message_id: String,
    }
    if bytes.len() > limits::MAX_MESSAGE_BYTES {
        return None;
    }
    let peek: Peek = serde_json::from_slice(bytes).ok()?;
    MessageId::new(peek.envelope.message_id).ok()
}

/// The message's content: its JSON without the envelope. Audit and determinism compare this.
pub fn content<M: serde::Serialize>(message: &M) -> serde_json::Value {
    let mut v = serde_json::to_value(message).expect("messages serialize to JSON");
    if let Some(obj) = v.as_object_mut() {
        obj.remove("envelope");
    }
    v
}

/// SHA-256 (lowercase hex) of the message's content in canonical JSON (sorted keys).
pub fn content_digest<M: serde::Serialize>(message: &M) -> String {
    let bytes = serde_json::to_vec(&content(message)).expect("values serialize");
    crate::digest::sha256_hex(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::{AssetKind, AssetRef, Envelope, StageLatency};
    use crate::examples;
    use crate::messages::{Complaint, ErrorReport};
    use crate::{AnyMessage, Producer};

    fn complaint() -> Complaint {
        match examples::example(MessageKind::Complaint, &examples::route()) {
            AnyMessage::Complaint(c) => *c,
            _ => unreachable!("a complaint"),
        }
    }

    /// An envelope with every list at its limit and every text at its longest, all control
    /// characters (6 bytes each once escaped).
    fn largest_envelope() -> Envelope {
        let worst = |n: usize| "\u{1}".repeat(n);
        let mut e = Envelope::new(
            examples::route(),
            Producer {
                name: worst(128),
                version: worst(64),
            },
        );
        e.parents = (0..limits::MAX_LIST).map(|_| MessageId::random()).collect();
        e.assets = (0..limits::MAX_LIST)
            .map(|_| AssetRef {
                kind: AssetKind::SemanticDb,
                name: worst(128),
                version: worst(64),
                sha256: "0".repeat(64),
            })
            .collect();
        e.latencies = (0..limits::MAX_LIST)
            .map(|_| StageLatency {
                stage: worst(64),
                duration_ns: u64::MAX,
            })
            .collect();
        e
    }

    #[test]
    fn an_oversized_payload_is_refused_before_parsing() {
        let max = limits::max_payload_bytes(MessageKind::Complaint);
        // Not JSON at all: a parse would say `Malformed`; the length check comes first.
        let err = decode::<Complaint>(&vec![b'x'; max + 1]).expect_err("too large");
        assert_eq!(
            err,
            DecodeError::TooLarge {
                kind: "complaint",
                len: max + 1,
                max
            }
        );
        assert_eq!(err.field(), "<root>");
        assert_eq!(
            ErrorReport::cause_of(&err),
            crate::messages::ErrorCause::TooLarge
        );
        // At the limit, the payload is parsed (and found malformed).
        let err = decode::<Complaint>(&vec![b'x'; max]).expect_err("not JSON");
        assert!(matches!(err, DecodeError::Malformed { .. }), "{err}");
    }

    #[test]
    fn the_largest_complaint_and_error_report_fit_their_limit() {
        let mut c = complaint();
        c.envelope = largest_envelope();
        c.text = "\u{1}".repeat(limits::MAX_COMPLAINT_BYTES);
        let bytes = encode(&c).expect("the largest valid complaint encodes");
        assert!(bytes.len() <= limits::max_payload_bytes(MessageKind::Complaint));
        assert_eq!(decode::<Complaint>(&bytes).expect("decodes"), c);
        // The longest error report too.
        let report = ErrorReport::new(
            largest_envelope(),
            crate::messages::ErrorCause::Malformed,
            "\u{1}".repeat(limits::MAX_TEXT_BYTES),
        )
        .on_key(&"\u{1}".repeat(1024))
        .at_field(&"\u{1}".repeat(1024));
        let bytes = encode(&report).expect("the longest error report encodes");
        assert!(bytes.len() <= limits::max_payload_bytes(MessageKind::Error));
    }

    #[test]
    fn the_envelope_fits_the_overhead_budget() {
        let bytes = serde_json::to_vec(&largest_envelope()).expect("json");
        assert!(
            bytes.len() * 8 < limits::MESSAGE_OVERHEAD_BYTES,
            "the largest envelope is {} bytes",
            bytes.len()
        );
    }

    #[test]
    fn a_camera_frame_beyond_its_images_fits_the_overhead_budget() {
        let frame = examples::example(MessageKind::Camera, &examples::route());
        let AnyMessage::Camera(mut frame) = frame else {
            unreachable!("a camera frame")
        };
        frame.envelope = largest_envelope();
        let images = |f: &crate::messages::CameraFrame| {
            [&f.rgb, &f.depth]
                .into_iter()
                .map(|i| match i {
                    crate::messages::ImageData::Raw { data, .. }
                    | crate::messages::ImageData::Compressed { data, .. } => {
                        limits::base64_len(data.0.len())
                    }
                    crate::messages::ImageData::Reference { .. } => 0,
                })
                .sum::<usize>()
        };
        let bytes = encode(frame.as_ref()).expect("encodes");
        assert!(bytes.len() - images(&frame) < limits::MESSAGE_OVERHEAD_BYTES);
    }

    #[test]
    fn peek_reads_the_id_of_an_invalid_payload() {
        let c = complaint();
        let mut v = serde_json::to_value(&c).expect("json");
        v["text"] = serde_json::json!(42);
        let bytes = serde_json::to_vec(&v).expect("json");
        assert_eq!(peek_message_id(&bytes), Some(c.envelope.message_id));
        assert_eq!(peek_message_id(b"{\"envelope\":"), None);
    }
}
