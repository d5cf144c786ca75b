//! Typed validation and decoding errors.
//!
//! Every rejection names the field that failed (as a dotted path with indices, for example
//! `targets[0].candidates[2].normal`) and why.

use std::fmt;

/// One step of a field path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Segment {
    Field(&'static str),
    Index(usize),
}

/// Why a field was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Violation {
    #[error("value is not finite")]
    NonFinite,
    #[error("value {value} is outside [{min}, {max}]")]
    OutOfRange { value: f64, min: f64, max: f64 },
    #[error("has {len} elements, more than the limit of {max}")]
    TooMany { len: usize, max: usize },
    #[error("is {len} bytes long, more than the limit of {max}")]
    TooLong { len: usize, max: usize },
    #[error("must not be empty")]
    Empty,
    #[error("index {index} is out of bounds for {len} vertices")]
    IndexOutOfBounds { index: u64, len: usize },
    #[error("has {found} elements but must match {expected}")]
    LengthMismatch { found: usize, expected: usize },
    #[error("vector has norm {norm}, expected a unit vector")]
    NotUnit { norm: f64 },
    #[error("frame `{found}` is not allowed here, expected `{expected}`")]
    WrongFrame { found: String, expected: String },
    #[error("location `{location}` is not a location of organ `{organ}`")]
    UnknownLocation { organ: String, location: String },
    #[error("matrix is not symmetric positive semi-definite")]
    NotCovariance,
    #[error("schema_version {found} is not supported (this build reads {supported})")]
    SchemaVersion { found: u32, supported: u32 },
    #[error("{0}")]
    Other(String),
}

/// A rejected message: which field, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{}`: {violation}", self.field())]
pub struct ValidationError {
    /// Innermost segment first; reversed when displayed.
    path: Vec<Segment>,
    pub violation: Violation,
}

impl ValidationError {
    /// An error on the value itself; the caller adds the field names on the way out.
    pub fn new(violation: Violation) -> Self {
        Self {
            path: Vec::new(),
            violation,
        }
    }

    /// An error on the named field of the value.
    pub fn at(field: &'static str, violation: Violation) -> Self {
        Self::new(violation).in_field(field)
    }

    /// Prefixes the path with a field name (used while unwinding from nested values).
    #[must_use]
    pub fn in_field(mut self, field: &'static str) -> Self {
        self.path.push(Segment::Field(field));
        self
    }

    /// Prefixes the path with an array index.
    #[must_use]
    pub fn in_index(mut self, index: usize) -> Self {
        self.path.push(Segment::Index(index));
        self
    }

    /// The dotted field path, outermost first, for example `candidates[2].normal`.
    pub fn field(&self) -> String {
        let mut out = String::new();
        for seg in self.path.iter().rev() {
            match seg {
                Segment::Field(name) => {
                    if !out.is_empty() {
                        out.push('.');
                    }
                    out.push_str(name);
                }
                Segment::Index(i) => {
                    out.push('[');
                    out.push_str(&i.to_string());
                    out.push(']');
                }
            }
        }
        if out.is_empty() {
            "<root>".to_owned()
        } else {
            out
        }
    }
}

/// Why a payload could not be turned into a valid message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The payload is longer than its kind's limit ([`crate::limits::max_payload_bytes`]); it
    /// was refused before parsing.
    #[error("{kind} payload is {len} bytes long, more than the limit of {max}: not parsed")]
    TooLarge {
        kind: &'static str,
        len: usize,
        max: usize,
    },
    /// The bytes are not JSON, or the JSON does not have the message's shape.
    #[error("malformed {kind} message at `{field}`: {message}")]
    Malformed {
        kind: &'static str,
        field: String,
        message: String,
    },
    /// The JSON has the right shape but breaks a rule of the schema.
    #[error("invalid {kind} message: {error}")]
    Invalid {
        kind: &'static str,
        error: ValidationError,
    },
}

impl DecodeError {
    /// The field that failed, as a dotted path.
    pub fn field(&self) -> String {
        match self {
            DecodeError::TooLarge { .. } => "<root>".to_owned(),
            DecodeError::Malformed { field, .. } => field.clone(),
            DecodeError::Invalid { error, .. } => error.field(),
        }
    }
}

/// Why a key expression could not be built or parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error(
        "`{0}` is not a valid id: use 1-64 characters of [A-Za-z0-9_.-], starting with a letter or digit"
    )]
    BadId(String),
    #[error("`{0}` is not a SAMe key expression (expected same/v1/<site>/<bed>/<session>/<kind>)")]
    BadKey(String),
    #[error("`{0}` is not a message kind")]
    UnknownKind(String),
}

impl fmt::Display for Segment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Segment::Field(n) => write!(f, "{n}"),
            Segment::Index(i) => write!(f, "[{i}]"),
        }
    }
}
