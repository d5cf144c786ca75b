//! The systems `same eval csg` compares, run over an evaluation set and scored with
//! [`super::score_report`].
//!
//! - `lexical`: BM25 over the semantic database (the lexical baseline);
//! - `llm_only`: the local LLM without retrieval, choosing among the whole organ whitelist
//!   under the same grammar (the paper's no-retrieval baseline; one organ per item);
//! - `retrieval`: MiniLM retrieval and aggregation alone;
//! - `retrieval_llm`: retrieval refined by the LLM;
//! - `retrieval_no_curated`: retrieval over the database built without the curated table.
//!
//! Organs are cut at the grounding stage's fixed confidence rule (see [`crate::ground`]),
//! never padded to a fixed count; nothing here is fitted to the evaluation items.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use same_schemas::Evidence;
use same_schemas::vocab::{LocationKey, organs};
use serde::Serialize;

use super::{GoldItem, GroupBy, Prediction, ScoreOptions, Scores, score_report};
use crate::ground::jsonl::PredictionLine;
use crate::ground::{Grounder, check_text};
use crate::llm::{LlmReport, PromptCandidate, Refiner};

/// A system under evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SystemKind {
    Lexical,
    LlmOnly,
    Retrieval,
    RetrievalLlm,
    RetrievalNoCurated,
}

impl SystemKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Lexical => "lexical (BM25)",
            Self::LlmOnly => "LLM without retrieval",
            Self::Retrieval => "retrieval (MiniLM)",
            Self::RetrievalLlm => "retrieval + LLM",
            Self::RetrievalNoCurated => "retrieval, no curated table",
        }
    }
}

/// What answers the items of a system.
#[derive(Debug, Clone, Copy)]
pub enum Answerer<'a> {
    Grounder(&'a Grounder),
    LlmOnly(&'a Refiner),
}

/// Timings of one system's run, in milliseconds per item.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunTimings {
    pub per_item_ms: Vec<f64>,
    pub prefill_ms: Vec<f64>,
    pub decode_ms: Vec<f64>,
    pub prompt_tokens: Vec<usize>,
    /// Items where the LLM fell back to retrieval (budget or failure).
    pub llm_fallbacks: usize,
    /// Items that could not be grounded at all.
    pub failed: usize,
}

/// One system's predictions, scores and timings.
#[derive(Debug, Clone, Serialize)]
pub struct SystemRun {
    pub system: SystemKind,
    pub scores: BTreeMap<String, Scores>,
    pub timings: RunTimings,
    #[serde(skip)]
    pub lines: Vec<PredictionLine>,
}

impl From<&PredictionLine> for Prediction {
    fn from(l: &PredictionLine) -> Self {
        Self {
            organs: l.organs.iter().map(|o| o.as_str().to_owned()).collect(),
            locations: l
                .locations
                .iter()
                .map(|(o, ls)| {
                    (
                        o.as_str().to_owned(),
                        ls.iter().map(|l| l.as_str().to_owned()).collect(),
                    )
                })
                .collect(),
            task: l.task.map(|t| t.as_str().to_owned()),
        }
    }
}

/// The LLM's answer without retrieval: one organ of the whole whitelist, its location and
/// the task, as a prediction line, with the LLM's report when it answered.
pub fn llm_only_line(
    refiner: &Refiner,
    id: String,
    text: &str,
) -> (PredictionLine, Option<LlmReport>) {
    let failed = |e: String| PredictionLine {
        id: id.clone(),
        organs: Vec::new(),
        locations: BTreeMap::new(),
        task: None,
        confidence: 0.0,
        low_confidence: true,
        evidence: Vec::<Evidence>::new(),
        error: Some(e),
    };
    if let Err(e) = check_text(text) {
        return (failed(e.to_string()), None);
    }
    let candidates: Vec<PromptCandidate> = organs()
        .iter()
        .filter_map(|o| same_schemas::vocab::OrganKey::new(o.key))
        .map(|organ| PromptCandidate {
            organ,
            confidence: None,
            locations: Vec::new(),
            evidence: Vec::new(),
        })
        .collect();
    match refiner.choose(text, &candidates) {
        Ok(c) => {
            let organ = c.answer.organ;
            let location: LocationKey = c.answer.location.clone();
            let line = PredictionLine {
                id,
                organs: vec![organ],
                locations: [(organ, vec![location])].into_iter().collect(),
                task: Some(c.answer.task),
                confidence: c.organ_probability,
                low_confidence: c.organ_probability < 0.3,
                evidence: Vec::new(),
                error: None,
            };
            (line, Some(c.report))
        }
        Err(e) => (failed(e.to_string()), None),
    }
}

/// Runs `answerer` over `items`, timing each, and scores it (overall and by source).
pub fn run_system(
    system: SystemKind,
    answerer: Answerer<'_>,
    items: &[GoldItem],
    progress: &mut dyn FnMut(),
) -> SystemRun {
    let mut timings = RunTimings::default();
    let mut lines = Vec::with_capacity(items.len());
    for item in items {
        let started = Instant::now();
        let (line, report) = match answerer {
            Answerer::Grounder(g) => match g.ground(&item.text) {
                Ok(gr) => {
                    if matches!(gr.method, same_schemas::GroundingMethod::LlmFallback { .. }) {
                        timings.llm_fallbacks += 1;
                    }
                    (PredictionLine::grounded(item.id.clone(), &gr), gr.llm)
                }
                Err(e) => (PredictionLine::failed(item.id.clone(), &e), None),
            },
            Answerer::LlmOnly(r) => llm_only_line(r, item.id.clone(), &item.text),
        };
        if let Some(r) = report {
            timings.prefill_ms.push(r.prefill_ms);
            timings.decode_ms.push(r.decode_ms);
            timings.prompt_tokens.push(r.prompt_tokens);
        }
        timings.per_item_ms.push(ms(started.elapsed()));
        if line.error.is_some() {
            timings.failed += 1;
        }
        lines.push(line);
        progress();
    }
    let preds: BTreeMap<String, Prediction> =
        lines.iter().map(|l| (l.id.clone(), l.into())).collect();
    SystemRun {
        system,
        scores: score_report(
            items,
            &preds,
            ScoreOptions::default(),
            Some(GroupBy::Source),
        ),
        timings,
        lines,
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Whether `a`'s overall organ and location F1 (macro and micro) all beat `b`'s.
pub fn beats(a: &SystemRun, b: &SystemRun) -> bool {
    match (a.scores.get("all"), b.scores.get("all")) {
        (Some(x), Some(y)) => {
            x.organ.macro_f1 > y.organ.macro_f1
                && x.organ.micro_f1 > y.organ.micro_f1
                && x.location.macro_f1 > y.location.macro_f1
                && x.location.micro_f1 > y.location.micro_f1
        }
        _ => false,
    }
}
