//! `Command`: an instruction from triage, the robot or an operator.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::complaint::Sender;
use crate::envelope::Envelope;
use crate::error::ValidationError;
use crate::ids::MessageId;
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

/// What a command asks for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum CommandAction {
    /// The message named by `refers_to` was received.
    Acknowledge,
    /// Proceed with the message named by `refers_to`.
    Confirm,
    /// Stop the session.
    Cancel,
    /// Use the next-ranked candidate of the current probe initialization.
    NextCandidate,
    /// Ground the session again, optionally from an amended complaint text.
    Reground {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        text: Option<String>,
    },
}

/// A command addressed to a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Command {
    pub schema_version: u32,
    pub envelope: Envelope,
    pub action: CommandAction,
    /// The message the command is about, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refers_to: Option<MessageId>,
    pub issuer: Sender,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl Validate for Command {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        if let CommandAction::Reground { text: Some(t) } = &self.action {
            validate::non_empty_text(t, limits::MAX_COMPLAINT_BYTES)
                .map_err(|e| e.in_field("text").in_field("action"))?;
        }
        if let Some(r) = &self.reason {
            validate::text(r, limits::MAX_TEXT_BYTES).map_err(|e| e.in_field("reason"))?;
        }
        Ok(())
    }
}
