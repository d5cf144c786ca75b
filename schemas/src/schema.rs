//! The JSON Schemas of every message kind, as checked in under `schemas/json/`.

use crate::kind::MessageKind;
use crate::message::AnyMessage;

/// The pretty-printed JSON Schema of a kind's message, with a trailing newline.
pub fn json_schema_text(kind: MessageKind) -> String {
    let schema = AnyMessage::json_schema(kind);
    let mut s = serde_json::to_string_pretty(&schema).expect("schemas serialize");
    s.push('\n');
    s
}

/// The file name of a kind's checked-in schema: `<kind>.schema.json`.
pub fn file_name(kind: MessageKind) -> String {
    format!("{}.schema.json", kind.as_str())
}
