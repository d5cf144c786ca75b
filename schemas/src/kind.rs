//! Message kinds: the last chunk of a message's key expression, and the names that
//! `same publish <kind>` and `same schema --kind` take.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::KeyError;

/// Every kind of message SAMe exchanges.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum MessageKind {
    Complaint,
    Target,
    Camera,
    Observation,
    Body,
    Anatomy,
    ProbeInit,
    Command,
    Outcome,
    Status,
    Error,
}

impl MessageKind {
    /// All kinds, in pipeline order.
    pub const ALL: [MessageKind; 11] = [
        MessageKind::Complaint,
        MessageKind::Target,
        MessageKind::Camera,
        MessageKind::Observation,
        MessageKind::Body,
        MessageKind::Anatomy,
        MessageKind::ProbeInit,
        MessageKind::Command,
        MessageKind::Outcome,
        MessageKind::Status,
        MessageKind::Error,
    ];

    /// The kind's key chunk, for example `probe_init`.
    pub fn as_str(self) -> &'static str {
        match self {
            MessageKind::Complaint => "complaint",
            MessageKind::Target => "target",
            MessageKind::Camera => "camera",
            MessageKind::Observation => "observation",
            MessageKind::Body => "body",
            MessageKind::Anatomy => "anatomy",
            MessageKind::ProbeInit => "probe_init",
            MessageKind::Command => "command",
            MessageKind::Outcome => "outcome",
            MessageKind::Status => "status",
            MessageKind::Error => "error",
        }
    }

    /// The Rust and JSON Schema type name of the kind's message.
    pub fn type_name(self) -> &'static str {
        match self {
            MessageKind::Complaint => "Complaint",
            MessageKind::Target => "GroundedTarget",
            MessageKind::Camera => "CameraFrame",
            MessageKind::Observation => "BodyObservation",
            MessageKind::Body => "BodyState",
            MessageKind::Anatomy => "AnatomyState",
            MessageKind::ProbeInit => "ProbeInitialization",
            MessageKind::Command => "Command",
            MessageKind::Outcome => "Outcome",
            MessageKind::Status => "AgentStatus",
            MessageKind::Error => "ErrorReport",
        }
    }

    /// The schema name used in MCAP channels and Foxglove: `same.<TypeName>`.
    pub fn schema_name(self) -> String {
        format!("same.{}", self.type_name())
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for MessageKind {
    type Err = KeyError;
    fn from_str(s: &str) -> Result<Self, KeyError> {
        MessageKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| KeyError::UnknownKind(s.to_owned()))
    }
}
