//! `GroundedTarget`: the CSG output `(o, tau, r)` with secondary targets and evidence.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::ids::{ComplaintId, MessageId};
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};
use crate::vocab::{LocationKey, OrganKey};

/// The task type `tau` of an ultrasound scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TaskType {
    Localization,
    Screening,
    StandardView,
    FollowUp,
    Guidance,
    FastExam,
}

impl TaskType {
    /// All task types.
    pub const ALL: [TaskType; 6] = [
        TaskType::Localization,
        TaskType::Screening,
        TaskType::StandardView,
        TaskType::FollowUp,
        TaskType::Guidance,
        TaskType::FastExam,
    ];

    /// The task's snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskType::Localization => "localization",
            TaskType::Screening => "screening",
            TaskType::StandardView => "standard_view",
            TaskType::FollowUp => "follow_up",
            TaskType::Guidance => "guidance",
            TaskType::FastExam => "fast_exam",
        }
    }
}

/// A location within an organ with its score in `[0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RankedLocation {
    pub location: LocationKey,
    pub score: f64,
}

/// One target: organ `o`, ranked locations `r`, task `tau`, and a calibrated confidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TargetSpec {
    pub organ: OrganKey,
    /// Locations of `organ`, best first. Never empty: `whole` at least.
    pub locations: Vec<RankedLocation>,
    pub task: TaskType,
    /// Calibrated confidence in `[0, 1]` that this organ is to be scanned.
    pub confidence: f64,
}

impl Validate for TargetSpec {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.locations.is_empty() {
            return Err(ValidationError::at("locations", Violation::Empty));
        }
        validate::count(self.locations.len(), limits::MAX_RANKED)
            .map_err(|e| e.in_field("locations"))?;
        for (i, l) in self.locations.iter().enumerate() {
            let at = |e: ValidationError| e.in_index(i).in_field("locations");
            if !self.organ.has_location(&l.location) {
                return Err(at(ValidationError::at(
                    "location",
                    Violation::UnknownLocation {
                        organ: self.organ.as_str().into(),
                        location: l.location.as_str().into(),
                    },
                )));
            }
            validate::in_range(l.score, 0.0, 1.0).map_err(|e| at(e.in_field("score")))?;
            if i > 0 && l.score > self.locations[i - 1].score {
                return Err(at(ValidationError::at(
                    "score",
                    Violation::Other("locations must be ranked best first".into()),
                )));
            }
        }
        validate::in_range(self.confidence, 0.0, 1.0).map_err(|e| e.in_field("confidence"))
    }
}

/// One retrieved unit of the semantic prior that supports the grounding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Evidence {
    /// The unit's id in the semantic prior database.
    pub unit_id: String,
    /// Cosine similarity of the unit to the complaint, in `[-1, 1]`.
    pub score: f64,
    pub organ: OrganKey,
    #[serde(default)]
    pub locations: Vec<LocationKey>,
    /// The unit's symptom text `s`.
    pub symptom: String,
    /// An excerpt of the unit's text basis `b`, for traceability.
    pub basis: String,
    /// The source the unit was distilled from, for example `disease_ontology`.
    pub source: String,
}

impl Validate for Evidence {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::non_empty_text(&self.unit_id, 128).map_err(|e| e.in_field("unit_id"))?;
        validate::in_range(self.score, -1.0, 1.0).map_err(|e| e.in_field("score"))?;
        validate::count(self.locations.len(), limits::MAX_RANKED)
            .map_err(|e| e.in_field("locations"))?;
        validate::text(&self.symptom, limits::MAX_TEXT_BYTES).map_err(|e| e.in_field("symptom"))?;
        validate::text(&self.basis, limits::MAX_TEXT_BYTES).map_err(|e| e.in_field("basis"))?;
        validate::text(&self.source, 128).map_err(|e| e.in_field("source"))
    }
}

/// How the grounding was computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "mode", rename_all = "snake_case")]
pub enum GroundingMethod {
    /// Retrieval and aggregation only.
    Retrieval,
    /// Retrieval, refined by the local LLM.
    RetrievalLlm { model: String },
    /// The LLM was asked but ran out of its token or time budget; retrieval only.
    LlmFallback { reason: String },
}

/// The CSG output for one complaint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroundedTarget {
    pub schema_version: u32,
    pub envelope: Envelope,
    pub complaint_id: ComplaintId,
    /// The `Complaint` message this answers.
    pub complaint_message: MessageId,
    pub primary: TargetSpec,
    /// Further organs above the confidence cut, best first.
    #[serde(default)]
    pub secondary: Vec<TargetSpec>,
    /// Retrieved units, best first.
    #[serde(default)]
    pub evidence: Vec<Evidence>,
    pub method: GroundingMethod,
    /// True when the complaint carried too little signal for a confident answer.
    #[serde(default)]
    pub low_confidence: bool,
}

impl Validate for GroundedTarget {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        self.primary.validate().map_err(|e| e.in_field("primary"))?;
        validate::each(&self.secondary, limits::MAX_RANKED).map_err(|e| e.in_field("secondary"))?;
        validate::each(&self.evidence, limits::MAX_RANKED).map_err(|e| e.in_field("evidence"))
    }
}
