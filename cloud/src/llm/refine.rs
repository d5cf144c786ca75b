//! The refinement stage: the model reads the complaint and the retrieved candidates and
//! chooses the primary organ, its location and the task, under the grammar.
//!
//! The organ field may only be one of the candidates given, the location one of that organ's
//! locations in the vocabulary, the task one of the six task types. The prompt is refused
//! before any forward pass when it is over the token budget, and decoding stops once the
//! time budget is spent; either way the caller falls back to retrieval alone.

use std::time::Instant;

use same_schemas::TaskType;
use same_schemas::vocab::{LocationKey, OrganKey};

use super::answer::LlmAnswer;
use super::decode::{ConstrainedDecoder, DecodeTimings, FieldName};
use super::model::LocalLlm;
use super::prompt::{PromptCandidate, SYSTEM, user_message};
use super::{LlmError, LlmReport};

/// The fields of the answer object, in order.
const FIELDS: [FieldName; 3] = [FieldName("organ"), FieldName("location"), FieldName("task")];

/// What the model chose, with the masked probability of each choice.
#[derive(Debug, Clone, PartialEq)]
pub struct LlmChoice {
    pub answer: LlmAnswer,
    pub organ_probability: f64,
    pub location_probability: f64,
    pub task_probability: f64,
    pub report: LlmReport,
}

/// Asks the local model to choose among candidates.
#[derive(Debug)]
pub struct Refiner {
    llm: LocalLlm,
}

impl Refiner {
    /// The stage over `llm`, with the prompt's fixed system turn run through it once.
    pub fn new(mut llm: LocalLlm) -> Result<Self, LlmError> {
        let prefix = llm
            .config()
            .template
            .system_prefix(llm.tokenizer(), SYSTEM)?;
        llm.prime(&prefix)?;
        Ok(Self { llm })
    }

    pub fn llm(&self) -> &LocalLlm {
        &self.llm
    }

    /// The model's choice for `complaint` among `candidates` (never empty; duplicates are
    /// ignored).
    pub fn choose(
        &self,
        complaint: &str,
        candidates: &[PromptCandidate],
    ) -> Result<LlmChoice, LlmError> {
        let mut organs: Vec<OrganKey> = Vec::new();
        for c in candidates {
            if !organs.contains(&c.organ) {
                organs.push(c.organ);
            }
        }
        if organs.is_empty() {
            return Err(LlmError::Grammar("no candidate organ".into()));
        }
        let config = self.llm.config();
        let tok = self.llm.tokenizer();
        let prompt = config
            .template
            .render(tok, SYSTEM, &user_message(complaint, candidates))?;
        // The object's opening text adds a few tokens; count them in.
        let tokens = prompt.len() + 8;
        if tokens > config.budget.max_prompt_tokens {
            return Err(LlmError::OverPrompt {
                tokens,
                max: config.budget.max_prompt_tokens,
            });
        }
        let organ_options: Vec<String> = organs.iter().map(|o| o.as_str().to_owned()).collect();
        let task_options: Vec<String> = TaskType::ALL
            .iter()
            .map(|t| t.as_str().to_owned())
            .collect();
        let decoder = ConstrainedDecoder::new(tok);
        let started = Instant::now();
        let deadline = (started + config.budget.max_time, config.budget.max_time);
        let decoded = self.llm.session(|lm| {
            decoder.decode_object(
                lm,
                &prompt,
                &FIELDS,
                |i, chosen| match i {
                    0 => organ_options.clone(),
                    1 => chosen
                        .first()
                        .and_then(|c| organs.get(c.index))
                        .map(|o| o.info().locations.iter().map(|l| (*l).to_owned()).collect())
                        .unwrap_or_else(|| vec![LocationKey::WHOLE.as_str().to_owned()]),
                    _ => task_options.clone(),
                },
                Some(deadline),
            )
        })?;
        let answer = LlmAnswer::parse(&decoded.text, &organs)?;
        let p = |i: usize| decoded.choices.get(i).map_or(0.0, |c| c.probability);
        Ok(LlmChoice {
            answer,
            organ_probability: p(0),
            location_probability: p(1),
            task_probability: p(2),
            report: LlmReport::new(self.llm.name(), &decoded.timings, decoded.text.clone()),
        })
    }
}

impl LlmReport {
    fn new(model: &str, t: &DecodeTimings, text: String) -> Self {
        Self {
            model: model.to_owned(),
            prompt_tokens: t.prompt_tokens,
            sampled_tokens: t.sampled_tokens,
            forced_tokens: t.forced_tokens,
            prefill_ms: t.prefill.as_secs_f64() * 1e3,
            decode_ms: t.decode.as_secs_f64() * 1e3,
            output: text,
        }
    }
}
