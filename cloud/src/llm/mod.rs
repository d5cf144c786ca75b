//! The local LLM that refines retrieval: a quantized GGUF model on candle, prompted with the
//! complaint (as data) and the retrieved candidates, decoded under a grammar that only admits
//! whitelisted organs, locations and task types.
//!
//! - [`tokenizer`]: byte-level BPE built from the GGUF metadata.
//! - [`model`]: the GGUF model (`llama`, `qwen2`, `qwen3`) and its contexts.
//! - [`grammar`]: the byte-level mask of a choice among whitelisted strings.
//! - [`decode`]: greedy constrained decoding of the answer object.
//! - [`prompt`]: the chat templates and the prompt.
//! - [`answer`]: the typed answer, checked against the whitelist.
//! - [`refine`]: the stage that asks the model to choose among candidates.
//!
//! Another model drops in by configuration: [`LlmConfig`] names the GGUF file and its chat
//! template; the architecture and tokenizer come from the file.

pub mod answer;
pub mod decode;
pub mod grammar;
pub mod model;
pub mod prompt;
pub mod refine;
pub mod tokenizer;

use std::path::{Path, PathBuf};
use std::time::Duration;

pub use answer::{AnswerError, LlmAnswer};
pub use model::LocalLlm;
pub use prompt::{ChatTemplate, PromptCandidate};
pub use refine::{LlmChoice, Refiner};

/// The pinned model's file inside the models directory.
pub const SMOLLM2_GGUF: &str = "smollm2/SmolLM2-135M-Instruct.Q4_1.gguf";

/// Limits of one refinement; past either, the grounding falls back to retrieval alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LlmBudget {
    /// Most prompt tokens (system, complaint, candidates and the answer's opening).
    pub max_prompt_tokens: usize,
    /// Most wall time from the start of the prompt's forward pass to the answer.
    pub max_time: Duration,
}

impl Default for LlmBudget {
    /// 1,536 prompt tokens (a 16 kB complaint does not fit; a clinical one does, with eight
    /// candidates) and 10 s, a bound well above the measured p50 on two CPU cores.
    fn default() -> Self {
        Self {
            max_prompt_tokens: 1536,
            max_time: Duration::from_secs(10),
        }
    }
}

/// How the weight matrices are held in memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightFormat {
    /// As quantized in the file (least memory; candle's scalar kernels for some formats).
    Quantized,
    /// Expanded to `f32` at load (fast SIMD matrix products; 4 bytes per parameter).
    F32,
}

/// Which model, how to prompt it, and its limits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LlmConfig {
    /// The GGUF file.
    pub gguf: PathBuf,
    pub template: ChatTemplate,
    pub budget: LlmBudget,
    pub weights: WeightFormat,
}

impl LlmConfig {
    /// SmolLM2-135M-Instruct (ChatML) in the models directory `models_dir`.
    pub fn smollm2(models_dir: &Path) -> Self {
        Self {
            gguf: models_dir.join(SMOLLM2_GGUF),
            template: ChatTemplate::ChatMl,
            budget: LlmBudget::default(),
            weights: WeightFormat::F32,
        }
    }
}

/// What one refinement cost and produced.
#[derive(Debug, Clone, PartialEq)]
pub struct LlmReport {
    pub model: String,
    pub prompt_tokens: usize,
    /// Tokens chosen by the model under the mask.
    pub sampled_tokens: usize,
    /// Tokens fixed by the grammar.
    pub forced_tokens: usize,
    /// The prompt's forward pass, in milliseconds.
    pub prefill_ms: f64,
    /// Decoding after the prompt, in milliseconds.
    pub decode_ms: f64,
    /// The generated JSON text.
    pub output: String,
}

/// Why the LLM could not answer.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Model { path: PathBuf, message: String },
    #[error("tokenizer: {0}")]
    Tokenizer(String),
    #[error("unsupported model: {0}")]
    Unsupported(String),
    #[error("forward pass: {0}")]
    Forward(String),
    #[error("grammar: {0}")]
    Grammar(String),
    #[error("the prompt is {tokens} tokens, over the budget of {max}")]
    OverPrompt { tokens: usize, max: usize },
    #[error("over the time budget of {budget:?} after {elapsed:?}")]
    OverTime { elapsed: Duration, budget: Duration },
    #[error(transparent)]
    Answer(#[from] AnswerError),
}

impl LlmError {
    fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_owned(),
            source,
        }
    }

    fn model(path: &Path, e: candle_core::Error) -> Self {
        Self::Model {
            path: path.to_owned(),
            message: e.to_string(),
        }
    }

    /// Whether the error is a budget running out (the grounding falls back, flagged) rather
    /// than a failure of the model.
    pub fn is_budget(&self) -> bool {
        matches!(self, Self::OverPrompt { .. } | Self::OverTime { .. })
    }
}
