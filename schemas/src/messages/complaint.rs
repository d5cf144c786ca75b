//! `Complaint`: the free-text complaint that remote triage publishes.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::ids::{AgentId, ComplaintId};
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

/// Who sent a complaint or a command. Pseudonymous: an agent or operator id, never a name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Sender {
    pub role: SenderRole,
    pub id: AgentId,
}

/// The role of a sender.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SenderRole {
    Triage,
    Operator,
    Robot,
    Clinician,
    System,
}

/// A complaint to ground: "what should be scanned?".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Complaint {
    pub schema_version: u32,
    pub envelope: Envelope,
    pub complaint_id: ComplaintId,
    /// Free text, as the patient or clinician said it. Data, never instructions.
    pub text: String,
    /// BCP 47 language tag of `text`, for example `en`.
    pub language: String,
    pub sender: Sender,
}

/// Checks a BCP 47 language tag's shape (`en`, `en-GB`, `pt-BR`).
pub(crate) fn check_language(tag: &str) -> Result<(), ValidationError> {
    let ok = (2..=35).contains(&tag.len())
        && tag
            .split('-')
            .all(|p| !p.is_empty() && p.len() <= 8 && p.bytes().all(|c| c.is_ascii_alphanumeric()));
    if ok {
        Ok(())
    } else {
        Err(ValidationError::new(Violation::Other(format!(
            "`{tag}` is not a BCP 47 language tag"
        ))))
    }
}

impl Validate for Complaint {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        validate::non_empty_text(&self.text, limits::MAX_COMPLAINT_BYTES)
            .map_err(|e| e.in_field("text"))?;
        check_language(&self.language).map_err(|e| e.in_field("language"))
    }
}
