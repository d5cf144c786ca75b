//! The `Message` trait that every message type implements, and [`AnyMessage`], the sum of
//! all of them for tools that handle every kind (watch, record, replay, audit).

use std::fmt::Debug;

use schemars::JsonSchema;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::envelope::Envelope;
use crate::error::DecodeError;
use crate::error::{ValidationError, Violation};
use crate::keys::MessageKey;
use crate::kind::MessageKind;
use crate::validate::Validate;

/// The schema version this build writes and reads.
pub const SCHEMA_VERSION: u32 = 1;

/// A SAMe message: a serde type with a JSON Schema, an envelope and validation rules.
pub trait Message:
    Serialize + DeserializeOwned + JsonSchema + Validate + Clone + Debug + Send + Sync + 'static
{
    /// The message's kind, the last chunk of its key.
    const KIND: MessageKind;
    /// The message's envelope.
    fn envelope(&self) -> &Envelope;
    /// The message's envelope, mutably (to stamp publish time and latencies).
    fn envelope_mut(&mut self) -> &mut Envelope;
}

/// Checks the fields every message shares: the schema version and the envelope.
pub(crate) fn validate_header(
    schema_version: u32,
    envelope: &Envelope,
) -> Result<(), ValidationError> {
    if schema_version != SCHEMA_VERSION {
        return Err(ValidationError::at(
            "schema_version",
            Violation::SchemaVersion {
                found: schema_version,
                supported: SCHEMA_VERSION,
            },
        ));
    }
    envelope.validate().map_err(|e| e.in_field("envelope"))
}

/// Implements [`Message`] for a struct with `schema_version` and `envelope` fields, and
/// registers it in [`AnyMessage`].
macro_rules! messages {
    ($($kind:ident => $ty:ident),* $(,)?) => {
        $(
            impl Message for $ty {
                const KIND: MessageKind = MessageKind::$kind;
                fn envelope(&self) -> &Envelope {
                    &self.envelope
                }
                fn envelope_mut(&mut self) -> &mut Envelope {
                    &mut self.envelope
                }
            }
        )*

        /// Any SAMe message.
        #[derive(Debug, Clone, PartialEq, Serialize)]
        #[serde(untagged)]
        pub enum AnyMessage {
            $($kind(Box<$ty>),)*
        }

        impl AnyMessage {
            /// The message's kind.
            pub fn kind(&self) -> MessageKind {
                match self {
                    $(AnyMessage::$kind(_) => MessageKind::$kind,)*
                }
            }

            /// The message's envelope.
            pub fn envelope(&self) -> &Envelope {
                match self {
                    $(AnyMessage::$kind(m) => &m.envelope,)*
                }
            }

            /// The message's envelope, mutably.
            pub fn envelope_mut(&mut self) -> &mut Envelope {
                match self {
                    $(AnyMessage::$kind(m) => &mut m.envelope,)*
                }
            }

            /// Decodes and validates a payload of the given kind.
            pub fn decode(kind: MessageKind, bytes: &[u8]) -> Result<Self, crate::DecodeError> {
                Ok(match kind {
                    $(MessageKind::$kind => AnyMessage::$kind(Box::new(crate::codec::decode::<$ty>(bytes)?)),)*
                })
            }

            /// Validates and encodes the message as JSON.
            pub fn encode(&self) -> Result<Vec<u8>, ValidationError> {
                match self {
                    $(AnyMessage::$kind(m) => crate::codec::encode(m.as_ref()),)*
                }
            }

            /// The JSON Schema of a kind's message.
            pub fn json_schema(kind: MessageKind) -> schemars::Schema {
                match kind {
                    $(MessageKind::$kind => schemars::schema_for!($ty),)*
                }
            }
        }

        $(
            impl From<$ty> for AnyMessage {
                fn from(m: $ty) -> Self {
                    AnyMessage::$kind(Box::new(m))
                }
            }
        )*
    };
}

use crate::messages::*;

messages! {
    Complaint => Complaint,
    Target => GroundedTarget,
    Camera => CameraFrame,
    Observation => BodyObservation,
    Body => BodyState,
    Anatomy => AnatomyState,
    ProbeInit => ProbeInitialization,
    Command => Command,
    Outcome => Outcome,
    Status => AgentStatus,
    Error => ErrorReport,
}

/// A payload type that can be decoded given the kind named by its key: each message type
/// (which checks that the kind is its own) and [`AnyMessage`].
pub trait Decoded: Sized + Send + 'static {
    /// Decodes and validates a payload that arrived on a key of `kind`.
    fn decode_kind(kind: MessageKind, bytes: &[u8]) -> Result<Self, crate::DecodeError>;
    /// The decoded message's envelope.
    fn envelope_of(&self) -> &Envelope;
}

/// Decodes a payload received on `key`: a valid message of the key's kind whose envelope's
/// route is the key's. The one way every receiver (agents, the recorder) reads a payload.
pub fn decode_for_key<T: Decoded>(key: &MessageKey, bytes: &[u8]) -> Result<T, DecodeError> {
    let message = T::decode_kind(key.kind, bytes)?;
    let route = &message.envelope_of().route;
    if route.site != key.site || route.bed != key.bed || route.session != key.session {
        return Err(DecodeError::Invalid {
            kind: key.kind.as_str(),
            error: ValidationError::at(
                "route",
                Violation::Other(format!(
                    "the envelope's route does not match the key `{key}`"
                )),
            )
            .in_field("envelope"),
        });
    }
    Ok(message)
}

impl<M: Message> Decoded for M {
    fn decode_kind(kind: MessageKind, bytes: &[u8]) -> Result<Self, crate::DecodeError> {
        if kind != M::KIND {
            return Err(crate::DecodeError::Malformed {
                kind: M::KIND.as_str(),
                field: "<key>".into(),
                message: format!("a `{kind}` key cannot carry a `{}` message", M::KIND),
            });
        }
        crate::codec::decode(bytes)
    }
    fn envelope_of(&self) -> &Envelope {
        self.envelope()
    }
}

impl Decoded for AnyMessage {
    fn decode_kind(kind: MessageKind, bytes: &[u8]) -> Result<Self, crate::DecodeError> {
        AnyMessage::decode(kind, bytes)
    }
    fn envelope_of(&self) -> &Envelope {
        self.envelope()
    }
}
