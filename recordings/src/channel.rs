//! How a recording lays out its channels: one per (key expression, message kind), plus one
//! schema-less channel per key for payloads that did not decode, plus Foxglove visualisation
//! channels.

use same_schemas::MessageKind;

/// Message encoding of every channel: one JSON document per message.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of the SAMe and Foxglove schemas.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Channel metadata key set to `true` on the channels of payloads recorded undecoded.
pub const UNDECODED_METADATA_KEY: &str = "same.undecoded";

/// What a channel carries.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ChannelKind {
    /// Decoded, valid SAMe messages of one kind, schema `same.<TypeName>`.
    Message(MessageKind),
    /// Payloads that did not decode (bad key, bad JSON, invalid content), kept byte for byte
    /// on a schema-less channel.
    Undecoded,
    /// Messages of another named schema, such as `foxglove.SceneUpdate`.
    Other(String),
}

impl ChannelKind {
    /// The kind of a channel, from its schema name and metadata.
    pub(crate) fn classify(schema_name: Option<&str>, undecoded: bool) -> Self {
        match schema_name {
            _ if undecoded => ChannelKind::Undecoded,
            None | Some("") => ChannelKind::Undecoded,
            Some(name) => MessageKind::ALL
                .into_iter()
                .find(|k| k.schema_name() == name)
                .map_or_else(|| ChannelKind::Other(name.to_owned()), ChannelKind::Message),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classifies_every_kind_by_schema_name() {
        for kind in MessageKind::ALL {
            let name = kind.schema_name();
            assert_eq!(
                ChannelKind::classify(Some(&name), false),
                ChannelKind::Message(kind)
            );
        }
        assert_eq!(ChannelKind::classify(None, false), ChannelKind::Undecoded);
        assert_eq!(
            ChannelKind::classify(Some("same.Complaint"), true),
            ChannelKind::Undecoded
        );
        assert_eq!(
            ChannelKind::classify(Some("foxglove.SceneUpdate"), false),
            ChannelKind::Other("foxglove.SceneUpdate".into())
        );
    }
}
