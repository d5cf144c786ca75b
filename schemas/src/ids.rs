//! Identifiers that are safe inside a key expression.
//!
//! Ids are random or pseudonymous: never a patient name or another direct identifier. Each is
//! 1-64 characters of `[A-Za-z0-9_.-]` starting with a letter or digit, so it is exactly one
//! chunk of a Zenoh key expression and cannot contain a wildcard (`*`, `**`), `$` or `/`.
//! The id `_` alone is reserved for "not applicable" (see [`SiteId::na`]): for example the site,
//! bed and session of the cloud agent's own status. No real id can be `_`.

use std::borrow::Cow;
use std::fmt;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::{Deserialize, Serialize};

use crate::error::KeyError;

/// The reserved id meaning "not applicable".
pub const NOT_APPLICABLE: &str = "_";

/// Longest id, in bytes.
pub const MAX_ID_LEN: usize = 64;

/// Whether `s` is a valid id.
pub fn is_valid_id(s: &str) -> bool {
    let b = s.as_bytes();
    s == NOT_APPLICABLE
        || !b.is_empty()
            && b.len() <= MAX_ID_LEN
            && b[0].is_ascii_alphanumeric()
            && b.iter()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, b'_' | b'.' | b'-'))
}

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        #[serde(try_from = "String", into = "String")]
        pub struct $name(String);

        impl $name {
            /// Checks the id grammar.
            pub fn new(s: impl Into<String>) -> Result<Self, KeyError> {
                let s = s.into();
                if is_valid_id(&s) { Ok(Self(s)) } else { Err(KeyError::BadId(s)) }
            }

            /// A fresh random id (UUID v4, simple form).
            pub fn random() -> Self {
                Self(uuid::Uuid::new_v4().simple().to_string())
            }

            /// The reserved "not applicable" id, `_`.
            pub fn na() -> Self {
                Self(NOT_APPLICABLE.to_owned())
            }

            /// Whether this is the reserved "not applicable" id.
            pub fn is_na(&self) -> bool {
                self.0 == NOT_APPLICABLE
            }

            /// The id as text.
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }

        impl TryFrom<String> for $name {
            type Error = KeyError;
            fn try_from(s: String) -> Result<Self, KeyError> {
                Self::new(s)
            }
        }

        impl std::str::FromStr for $name {
            type Err = KeyError;
            fn from_str(s: &str) -> Result<Self, KeyError> {
                Self::new(s)
            }
        }

        impl From<$name> for String {
            fn from(id: $name) -> String {
                id.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({:?})", stringify!($name), self.0)
            }
        }

        impl JsonSchema for $name {
            fn schema_name() -> Cow<'static, str> {
                stringify!($name).into()
            }
            fn json_schema(_: &mut SchemaGenerator) -> Schema {
                json_schema!({
                    "type": "string",
                    "pattern": "^([A-Za-z0-9][A-Za-z0-9_.-]{0,63}|_)$",
                    "description": concat!(stringify!($name), ": a pseudonymous id, one key-expression chunk")
                })
            }
        }
    };
}

id_type!(
    /// A care site (hospital, ward), one key chunk.
    SiteId
);
id_type!(
    /// A bed within a site.
    BedId
);
id_type!(
    /// A scanning session: one complaint and everything computed from it.
    SessionId
);
id_type!(
    /// One message.
    MessageId
);
id_type!(
    /// One running agent instance.
    AgentId
);
id_type!(
    /// A complaint, as numbered by the triage system that sent it.
    ComplaintId
);
