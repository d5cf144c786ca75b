//! A quantized GGUF causal language model on candle (CPU), with its tokenizer read from the
//! same file. The architecture is the file's `general.architecture`: `llama` (SmolLM2,
//! Llama), `qwen2` or `qwen3`, so a larger model drops in by naming another file in
//! [`LlmConfig`].
//!
//! With [`WeightFormat::F32`] (the default) the quantized weight matrices are expanded to
//! `f32` at load: candle's CPU kernel for `Q4_1` is scalar, and the build targets baseline
//! x86-64, while `f32` matrices go through the `gemm` crate's kernels, which pick AVX2/FMA at
//! run time. The arithmetic is the dequantized model's, exactly; it costs 4 bytes per
//! parameter of memory (about 0.6 GB for SmolLM2-135M).

use std::fs::File;
use std::io::{Cursor, Seek};
use std::path::Path;
use std::sync::Mutex;

use candle_core::quantized::{GgmlDType, QTensor, gguf_file};
use candle_core::{Device, Tensor};
use candle_transformers::models::{quantized_llama, quantized_qwen2, quantized_qwen3};

use super::decode::LanguageModel;
use super::tokenizer::GgufTokenizer;
use super::{LlmConfig, LlmError, WeightFormat};

/// The model's weights, by architecture.
enum Weights {
    Llama(quantized_llama::ModelWeights),
    Qwen2(quantized_qwen2::ModelWeights),
    Qwen3(quantized_qwen3::ModelWeights),
}

impl Weights {
    fn forward(&mut self, x: &Tensor, pos: usize) -> candle_core::Result<Tensor> {
        match self {
            Self::Llama(m) => m.forward(x, pos),
            Self::Qwen2(m) => m.forward(x, pos),
            Self::Qwen3(m) => m.forward(x, pos),
        }
    }

    fn clear(&mut self) {
        match self {
            Self::Llama(m) => m.clear_kv_cache(),
            Self::Qwen2(m) => m.clear_kv_cache(),
            Self::Qwen3(m) => m.clear_kv_cache(),
        }
    }

    /// A copy sharing the weights, with its own KV cache; `None` where candle's model type
    /// cannot be copied (`qwen2`).
    fn snapshot(&self) -> Option<Self> {
        match self {
            Self::Llama(m) => Some(Self::Llama(m.clone())),
            Self::Qwen3(m) => Some(Self::Qwen3(m.clone())),
            Self::Qwen2(_) => None,
        }
    }
}

/// A prompt prefix already run through the model: its tokens and the model with their KV
/// cache.
struct Primed {
    tokens: Vec<u32>,
    weights: Weights,
}

/// A loaded model. Generation is serialised: one context at a time ([`LocalLlm::session`]).
pub struct LocalLlm {
    weights: Mutex<Weights>,
    primed: Option<Primed>,
    tokenizer: GgufTokenizer,
    config: LlmConfig,
    architecture: String,
    name: String,
    sha256: String,
}

impl std::fmt::Debug for LocalLlm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalLlm")
            .field("name", &self.name)
            .field("architecture", &self.architecture)
            .field("sha256", &self.sha256)
            .finish_non_exhaustive()
    }
}

fn file_sha256(path: &Path) -> Result<String, LlmError> {
    same_schemas::digest::sha256_file(path).map_err(|e| LlmError::io(path, e))
}

impl LocalLlm {
    /// Loads the GGUF file of `config` on the CPU.
    pub fn load(config: &LlmConfig) -> Result<Self, LlmError> {
        let path = &config.gguf;
        let sha256 = file_sha256(path)?;
        let mut file = File::open(path).map_err(|e| LlmError::io(path, e))?;
        let content = gguf_file::Content::read(&mut file).map_err(|e| LlmError::model(path, e))?;
        let tokenizer = GgufTokenizer::from_gguf(&content.metadata)?;
        let text = |key: &str| {
            content
                .metadata
                .get(key)
                .and_then(|v| v.to_string().ok())
                .cloned()
                .unwrap_or_default()
        };
        let architecture = text("general.architecture");
        let name = match text("general.name") {
            n if n.is_empty() => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            n => n,
        };
        let model = |e| LlmError::model(path, e);
        let weights = match config.weights {
            WeightFormat::Quantized => weights(&architecture, content, &mut file),
            WeightFormat::F32 => {
                let mut expanded = expand(&content, &mut file).map_err(model)?;
                let content = gguf_file::Content::read(&mut expanded).map_err(model)?;
                weights(&architecture, content, &mut expanded)
            }
        }
        .map_err(|e| match e {
            LoadError::Candle(e) => model(e),
            LoadError::Architecture(a) => {
                LlmError::Unsupported(format!("{}: architecture `{a}`", path.display()))
            }
        })?;
        Ok(Self {
            weights: Mutex::new(weights),
            primed: None,
            tokenizer,
            config: config.clone(),
            architecture,
            name,
            sha256,
        })
    }

    /// The model's tokenizer.
    pub fn tokenizer(&self) -> &GgufTokenizer {
        &self.tokenizer
    }

    pub fn config(&self) -> &LlmConfig {
        &self.config
    }

    /// The model's name (`general.name`, else the file name).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The sha256 of the GGUF file, hex.
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// Runs `prefix` through the model once and keeps its KV cache: a later context whose
    /// first tokens are `prefix` starts after it (the fixed system turn of a prompt). A no-op
    /// for architectures whose model cannot be copied.
    pub fn prime(&mut self, prefix: &[u32]) -> Result<(), LlmError> {
        let Some(mut weights) = self
            .weights
            .lock()
            .map_err(|_| LlmError::Unsupported("the model lock is poisoned".into()))?
            .snapshot()
        else {
            return Ok(());
        };
        weights.clear();
        let mut session = Session {
            weights: &mut weights,
            position: 0,
            vocab: self.tokenizer.vocab_size(),
            primed: None,
        };
        session.feed(prefix)?;
        self.primed = Some(Primed {
            tokens: prefix.to_vec(),
            weights,
        });
        Ok(())
    }

    /// A fresh context: runs `f` with the model, its KV cache empty (or holding the primed
    /// prefix), holding the model until `f` returns.
    pub fn session<T>(
        &self,
        f: impl FnOnce(&mut dyn LanguageModel) -> Result<T, LlmError>,
    ) -> Result<T, LlmError> {
        let mut weights = self
            .weights
            .lock()
            .map_err(|_| LlmError::Unsupported("the model lock is poisoned".into()))?;
        weights.clear();
        let mut session = Session {
            weights: &mut weights,
            position: 0,
            vocab: self.tokenizer.vocab_size(),
            primed: self.primed.as_ref(),
        };
        let out = f(&mut session);
        session.weights.clear();
        out
    }
}

enum LoadError {
    Candle(candle_core::Error),
    Architecture(String),
}

/// The weights of `architecture` from a GGUF `content` and its reader.
fn weights<R: std::io::Read + Seek>(
    architecture: &str,
    content: gguf_file::Content,
    reader: &mut R,
) -> Result<Weights, LoadError> {
    let device = Device::Cpu;
    let c = LoadError::Candle;
    Ok(match architecture {
        "llama" => Weights::Llama(
            quantized_llama::ModelWeights::from_gguf(content, reader, &device).map_err(c)?,
        ),
        "qwen2" => Weights::Qwen2(
            quantized_qwen2::ModelWeights::from_gguf(content, reader, &device).map_err(c)?,
        ),
        "qwen3" => Weights::Qwen3(
            quantized_qwen3::ModelWeights::from_gguf(content, reader, &device).map_err(c)?,
        ),
        other => return Err(LoadError::Architecture(other.to_owned())),
    })
}

/// The GGUF file re-encoded in memory with every quantized tensor expanded to `f32` (the
/// model then multiplies plain `f32` matrices).
fn expand<R: std::io::Read + Seek>(
    content: &gguf_file::Content,
    reader: &mut R,
) -> candle_core::Result<Cursor<Vec<u8>>> {
    let device = Device::Cpu;
    let mut names: Vec<&String> = content.tensor_infos.keys().collect();
    names.sort();
    let mut tensors: Vec<(&str, QTensor)> = Vec::with_capacity(names.len());
    for name in names {
        let q = content.tensor(reader, name, &device)?;
        let q = match q.dtype() {
            GgmlDType::F32 => q,
            _ => QTensor::quantize(&q.dequantize(&device)?, GgmlDType::F32)?,
        };
        tensors.push((name.as_str(), q));
    }
    let metadata: Vec<(&str, &gguf_file::Value)> = content
        .metadata
        .iter()
        .map(|(k, v)| (k.as_str(), v))
        .collect();
    let refs: Vec<(&str, &QTensor)> = tensors.iter().map(|(n, t)| (*n, t)).collect();
    let mut out = Cursor::new(Vec::new());
    gguf_file::write(&mut out, &metadata, &refs)?;
    out.set_position(0);
    Ok(out)
}

/// One context of a [`LocalLlm`].
struct Session<'m> {
    weights: &'m mut Weights,
    position: usize,
    vocab: usize,
    /// Used by the first feed, when it starts with the primed prefix.
    primed: Option<&'m Primed>,
}

impl LanguageModel for Session<'_> {
    fn feed(&mut self, tokens: &[u32]) -> Result<Vec<f32>, LlmError> {
        let mut tokens = tokens;
        if let Some(p) = self.primed.take()
            && self.position == 0
            && tokens.len() > p.tokens.len()
            && tokens.starts_with(&p.tokens)
            && let Some(w) = p.weights.snapshot()
        {
            *self.weights = w;
            self.position = p.tokens.len();
            tokens = &tokens[p.tokens.len()..];
        }
        if tokens.is_empty() {
            return Err(LlmError::Grammar("nothing to feed".into()));
        }
        let mut run = || -> candle_core::Result<Vec<f32>> {
            let x = Tensor::new(tokens, &Device::Cpu)?.unsqueeze(0)?;
            let logits = self.weights.forward(&x, self.position)?;
            logits.flatten_all()?.to_vec1::<f32>()
        };
        let all = run().map_err(|e| LlmError::Forward(e.to_string()))?;
        self.position += tokens.len();
        // The last position's logits (the models return only those; be safe if not).
        let start = all.len().saturating_sub(self.vocab);
        Ok(all[start..].to_vec())
    }
}
