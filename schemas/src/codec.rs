//! JSON encoding and decoding of messages, with validation on both sides.
//!
//! `decode` never panics: any byte string either yields a valid message or a
//! [`DecodeError`] that names the failing field.

use crate::error::{DecodeError, ValidationError};
use crate::ids::MessageId;
use crate::message::Message;

/// Validates a message and encodes it as JSON.
pub fn encode<M: Message>(message: &M) -> Result<Vec<u8>, ValidationError> {
    message.validate()?;
    Ok(serde_json::to_vec(message).expect("messages serialize to JSON: all map keys are strings"))
}

/// Decodes a JSON payload into a message and validates it.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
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
/// report can name the offending message.
pub fn peek_message_id(bytes: &[u8]) -> Option<MessageId> {
    let v: serde_json::Value = serde_json::from_slice(bytes).ok()?;
    let id = v.get("envelope")?.get("message_id")?.as_str()?;
    MessageId::new(id).ok()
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
