//! Fusion of the LLM's choice with the retrieval confidences.
//!
//! The model sees the best [`FusionParams::candidates`] organs of the vote, each with its
//! retrieval confidence `r_o`, its retrieved locations and the symptom texts of its best
//! units, and chooses one organ `o*` with masked probability `p*` (see
//! [`crate::llm::decode`]). The fused confidence of organ `o` is
//!
//! ```text
//! c_o = (1 − w) · r_o + w · p* · [o = o*]
//! ```
//!
//! with `w` = [`FusionParams::weight`] = 1/2: the two opinions weigh the same, a rule fixed
//! before any evaluation. Organs are ranked by `c_o` (ties by retrieval rank) and cut at the
//! same secondary cut as retrieval alone. The chosen organ's locations are the model's
//! location first, then its retrieved locations; the task is the cue rule's when a cue
//! matched, otherwise the model's (the cue rules encode the labelling guide; the model
//! decides only the default case).

use same_schemas::TaskType;

use super::OrganVote;
use super::aggregate::Retrieved;
use crate::llm::{LlmChoice, PromptCandidate};

/// How the LLM's choice is fused with retrieval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionParams {
    /// Organs of the vote offered to the model.
    pub candidates: usize,
    /// Symptom texts of each candidate's best units shown as evidence.
    pub evidence_per_organ: usize,
    /// Weight `w` of the model's choice.
    pub weight: f64,
}

impl Default for FusionParams {
    fn default() -> Self {
        Self {
            candidates: 5,
            evidence_per_organ: 1,
            weight: 0.5,
        }
    }
}

/// Longest evidence text shown to the model, in bytes.
const EVIDENCE_BYTES: usize = 60;

/// The prompt candidates: the best organs of `votes` with their confidences (`confidence(v)`),
/// retrieved locations and best units' symptoms.
pub(super) fn candidates(
    votes: &[OrganVote],
    retrieved: &[Retrieved<'_>],
    confidence: impl Fn(&OrganVote) -> f64,
    params: &FusionParams,
) -> Vec<PromptCandidate> {
    votes
        .iter()
        .take(params.candidates)
        .map(|v| PromptCandidate {
            organ: v.organ,
            confidence: Some(confidence(v)),
            locations: v
                .locations
                .iter()
                .take(3)
                .map(|(l, _)| l.as_str().to_owned())
                .collect(),
            evidence: retrieved
                .iter()
                .filter(|r| r.unit.organ == v.organ)
                .take(params.evidence_per_organ)
                .map(|r| super::truncate(&r.unit.symptom, EVIDENCE_BYTES))
                .collect(),
        })
        .collect()
}

/// The fused confidence `c_o` of an organ with retrieval confidence `r`.
pub(super) fn fused(r: f64, is_choice: bool, choice: &LlmChoice, params: &FusionParams) -> f64 {
    let w = params.weight.clamp(0.0, 1.0);
    let llm = if is_choice {
        choice.organ_probability
    } else {
        0.0
    };
    ((1.0 - w) * r + w * llm).clamp(0.0, 1.0)
}

/// The task: the cue rule's when a cue matched, else the model's.
pub(super) fn task(rule: TaskType, cue: Option<&str>, choice: &LlmChoice) -> TaskType {
    if cue.is_some() {
        rule
    } else {
        choice.answer.task
    }
}
