//! `AgentStatus`: an agent's health, versions and load.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::ValidationError;
use crate::ids::AgentId;
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

/// The role of an agent; also a chunk of its liveliness key.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AgentRole {
    Cloud,
    Edge,
    Recorder,
    Triage,
    Robot,
    Replay,
    Audit,
    Router,
    Monitor,
}

impl AgentRole {
    /// The role's key chunk.
    pub fn as_str(self) -> &'static str {
        match self {
            AgentRole::Cloud => "cloud",
            AgentRole::Edge => "edge",
            AgentRole::Recorder => "recorder",
            AgentRole::Triage => "triage",
            AgentRole::Robot => "robot",
            AgentRole::Replay => "replay",
            AgentRole::Audit => "audit",
            AgentRole::Router => "router",
            AgentRole::Monitor => "monitor",
        }
    }
}

/// An agent's coarse state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AgentState {
    Starting,
    Ready,
    Busy,
    /// Running, but something needs attention (see `warnings`).
    Degraded,
    Stopping,
}

/// An agent's status, published and served on its status queryable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct AgentStatus {
    pub schema_version: u32,
    pub envelope: Envelope,
    pub role: AgentRole,
    pub agent_id: AgentId,
    pub state: AgentState,
    /// Jobs waiting in the agent's work queue.
    pub queue_depth: u32,
    pub queue_capacity: u32,
    /// Whether a recorder's liveliness token is visible (every session should be recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorder_present: Option<bool>,
    /// Whether a cloud agent's liveliness token is visible, for agents that depend on one
    /// (the edge agents: without a cloud agent, new complaints are not grounded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cloud_present: Option<bool>,
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Payloads its subscribers rejected at the bus boundary since it started: too large,
    /// malformed or invalid, or dropped from a full subscriber queue.
    #[serde(default)]
    pub rejected: u64,
    /// Error reports about rejected payloads that its rate limiter suppressed since it
    /// started (each later report's `suppressed` says how many since the one before).
    #[serde(default)]
    pub suppressed_reports: u64,
    /// Seconds since the agent started.
    pub uptime_s: f64,
}

impl Validate for AgentStatus {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        validate::count(self.warnings.len(), limits::MAX_LIST)
            .map_err(|e| e.in_field("warnings"))?;
        for (i, w) in self.warnings.iter().enumerate() {
            validate::text(w, limits::MAX_TEXT_BYTES)
                .map_err(|e| e.in_index(i).in_field("warnings"))?;
        }
        validate::in_range(self.uptime_s, 0.0, 1e10).map_err(|e| e.in_field("uptime_s"))
    }
}
