//! The envelope every message carries: identity, provenance, assets and timing.
//!
//! Determinism and audit compare a message's content, never its envelope: two runs of the
//! same inputs with the same assets give the same content and different envelopes.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{ValidationError, Violation};
use crate::ids::{BedId, MessageId, SessionId, SiteId};
use crate::limits;
use crate::validate::{self, Validate};

/// Where a message belongs: a bed of a site, and a session there. The key expression of the
/// message is built from the same three ids (see [`crate::keys`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
pub struct Route {
    pub site: SiteId,
    pub bed: BedId,
    pub session: SessionId,
}

/// The software that produced a message.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Producer {
    /// Agent or tool name, for example `same-cloud`.
    pub name: String,
    /// Semantic version of the producer.
    pub version: String,
}

impl Validate for Producer {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::non_empty_text(&self.name, 128).map_err(|e| e.in_field("name"))?;
        validate::non_empty_text(&self.version, 64).map_err(|e| e.in_field("version"))
    }
}

/// The kind of a versioned asset.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AssetKind {
    /// The ARI organ and skeleton prior.
    Prior,
    /// The CSG semantic prior database.
    SemanticDb,
    /// The MakeHuman-derived body model.
    BodyModel,
    /// A neural network (embedding model, LLM, pose model).
    Model,
    /// A configuration file.
    Config,
}

/// One asset used to compute a message, pinned by content hash.
#[derive(
    Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
pub struct AssetRef {
    pub kind: AssetKind,
    /// Asset name, for example `all-minilm-l6-v2`.
    pub name: String,
    /// Asset version.
    pub version: String,
    /// Lowercase hex SHA-256 of the asset file.
    pub sha256: String,
}

impl Validate for AssetRef {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::non_empty_text(&self.name, 128).map_err(|e| e.in_field("name"))?;
        validate::non_empty_text(&self.version, 64).map_err(|e| e.in_field("version"))?;
        check_sha256(&self.sha256).map_err(|e| e.in_field("sha256"))
    }
}

/// Checks a lowercase hex SHA-256 digest.
pub fn check_sha256(s: &str) -> Result<(), ValidationError> {
    if s.len() == 64
        && s.bytes()
            .all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(&c))
    {
        Ok(())
    } else {
        Err(ValidationError::new(Violation::Other(
            "expected 64 lowercase hex digits of a SHA-256".into(),
        )))
    }
}

/// The time one stage took to compute the message.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct StageLatency {
    /// Stage name: `csg.retrieval`, `csg.llm`, `ari`, `ati`, `body.fit`, ...
    pub stage: String,
    /// Wall-clock duration, nanoseconds.
    pub duration_ns: u64,
}

/// Identity, provenance, assets and timing of one message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Envelope {
    pub message_id: MessageId,
    pub route: Route,
    /// Ids of the messages this one was computed from.
    #[serde(default)]
    pub parents: Vec<MessageId>,
    pub producer: Producer,
    /// Hashes of the assets used (prior, semantic DB, body model, models).
    #[serde(default)]
    pub assets: Vec<AssetRef>,
    /// Publish time, nanoseconds since the Unix epoch.
    pub publish_time_ns: u64,
    /// Stage latencies of the computation that produced the message.
    #[serde(default)]
    pub latencies: Vec<StageLatency>,
}

impl Envelope {
    /// A fresh envelope with a random message id, stamped now.
    pub fn new(route: Route, producer: Producer) -> Self {
        Self {
            message_id: MessageId::random(),
            route,
            parents: Vec::new(),
            producer,
            assets: Vec::new(),
            publish_time_ns: now_ns(),
            latencies: Vec::new(),
        }
    }

    /// Adds the parent message ids.
    #[must_use]
    pub fn with_parents(mut self, parents: impl IntoIterator<Item = MessageId>) -> Self {
        self.parents.extend(parents);
        self
    }

    /// Adds the asset references.
    #[must_use]
    pub fn with_assets(mut self, assets: impl IntoIterator<Item = AssetRef>) -> Self {
        self.assets.extend(assets);
        self
    }
}

impl Validate for Envelope {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::count(self.parents.len(), limits::MAX_LIST).map_err(|e| e.in_field("parents"))?;
        self.producer
            .validate()
            .map_err(|e| e.in_field("producer"))?;
        validate::each(&self.assets, limits::MAX_LIST).map_err(|e| e.in_field("assets"))?;
        validate::count(self.latencies.len(), limits::MAX_LIST)
            .map_err(|e| e.in_field("latencies"))?;
        for (i, l) in self.latencies.iter().enumerate() {
            validate::non_empty_text(&l.stage, 64)
                .map_err(|e| e.in_field("stage").in_index(i).in_field("latencies"))?;
        }
        Ok(())
    }
}

/// Nanoseconds since the Unix epoch, now.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}
