//! `ErrorReport`: a typed account of an input that was refused or a stage that failed.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{DecodeError, ValidationError};
use crate::ids::MessageId;
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

/// Why something was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCause {
    /// The payload is longer than its kind's limit (`schemas::limits::max_payload_bytes`);
    /// it was refused unparsed.
    TooLarge,
    /// The payload is not JSON or does not have the message's shape.
    Malformed,
    /// The message breaks a rule of its schema.
    Invalid,
    /// An input was too old, or computed from an outdated observation.
    Stale,
    /// The agent's work queue is full; the input was refused, not queued.
    Busy,
    /// A stage ran past its time budget.
    Timeout,
    /// A needed input (target, observation) is missing.
    MissingInput,
    /// No ray from the target meets the skin.
    NoAccess,
    /// A stage refused its input.
    Stage,
    Internal,
}

/// An error, published on the session's error key and recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ErrorReport {
    pub schema_version: u32,
    pub envelope: Envelope,
    pub cause: ErrorCause,
    /// The key expression of the offending input, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<String>,
    /// The offending message's id, if it could be read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message_id: Option<MessageId>,
    /// The field that failed, as a dotted path, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// The stage that failed (`csg`, `ari`, `ati`, `body.fit`, ...), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
    /// A human-readable account.
    pub text: String,
    /// How many reports the producer's rate limiter suppressed since its previous published
    /// report (of any subscription, kind and cause): rejected inputs that were counted and
    /// logged but not reported one by one. 0 (and absent) when none were.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub suppressed: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl ErrorReport {
    /// An error report about the input message `message_id`, for the reason `text`
    /// (truncated to the schema's limit).
    pub fn about(
        envelope: Envelope,
        cause: ErrorCause,
        message_id: MessageId,
        text: impl Into<String>,
    ) -> Self {
        Self {
            message_id: Some(message_id),
            ..Self::new(envelope, cause, text)
        }
    }

    /// An error report by `producer` about the input message whose envelope is `input`: on
    /// its route, with it as the parent.
    pub fn answering(
        input: &Envelope,
        producer: crate::Producer,
        cause: ErrorCause,
        text: impl Into<String>,
    ) -> Self {
        let envelope =
            Envelope::new(input.route.clone(), producer).with_parents([input.message_id.clone()]);
        Self::about(envelope, cause, input.message_id.clone(), text)
    }

    /// An error report for the reason `text` (truncated to the schema's limit), about no
    /// message in particular, or one whose id could not be read.
    pub fn new(envelope: Envelope, cause: ErrorCause, text: impl Into<String>) -> Self {
        let mut text = text.into();
        truncate(&mut text, limits::MAX_TEXT_BYTES);
        Self {
            schema_version: crate::SCHEMA_VERSION,
            envelope,
            cause,
            key: None,
            message_id: None,
            field: None,
            stage: None,
            text,
            suppressed: 0,
        }
    }

    /// Names the key expression of the offending input.
    #[must_use]
    pub fn on_key(mut self, key: &str) -> Self {
        self.key = Some(key.to_owned());
        self
    }

    /// Carries the count of reports suppressed since the previous one (see `suppressed`).
    #[must_use]
    pub fn with_suppressed(mut self, suppressed: u64) -> Self {
        self.suppressed = suppressed;
        self
    }

    /// Names the stage that failed.
    #[must_use]
    pub fn in_stage(mut self, stage: &str) -> Self {
        self.stage = Some(stage.to_owned());
        self
    }

    /// Names the field that failed, as a dotted path.
    #[must_use]
    pub fn at_field(mut self, field: &str) -> Self {
        self.field = Some(field.to_owned());
        self
    }

    /// The cause a report about the decode failure `err` names.
    pub fn cause_of(err: &DecodeError) -> ErrorCause {
        match err {
            DecodeError::TooLarge { .. } => ErrorCause::TooLarge,
            DecodeError::Malformed { .. } => ErrorCause::Malformed,
            DecodeError::Invalid { .. } => ErrorCause::Invalid,
        }
    }

    /// An error report for a payload that could not be decoded.
    pub fn from_decode(
        envelope: Envelope,
        key: Option<String>,
        message_id: Option<MessageId>,
        err: &DecodeError,
    ) -> Self {
        let cause = Self::cause_of(err);
        Self {
            key,
            message_id,
            field: Some(err.field()),
            ..Self::new(envelope, cause, err.to_string())
        }
    }
}

/// Cuts `s` to at most `max` bytes on a character boundary.
pub fn truncate(s: &mut String, max: usize) {
    if s.len() > max {
        let mut cut = max;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
    }
}

impl Validate for ErrorReport {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        if let Some(k) = &self.key {
            validate::text(k, 1024).map_err(|e| e.in_field("key"))?;
        }
        if let Some(f) = &self.field {
            validate::text(f, 1024).map_err(|e| e.in_field("field"))?;
        }
        validate::non_empty_text(&self.text, limits::MAX_TEXT_BYTES).map_err(|e| e.in_field("text"))
    }
}
