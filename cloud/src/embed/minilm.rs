//! all-MiniLM-L6-v2 sentence embeddings: candle's BERT encoder, mean pooling over the
//! attention mask, L2 normalisation.
//!
//! The model folder holds `config.json`, `model.safetensors`, `tokenizer.json`,
//! `sentence_bert_config.json` and `pooling_config.json`, as `deploy/fetch-models.sh` lays
//! them out. The shipped `tokenizer.json` pads and truncates every text to a fixed 128
//! tokens; [`MiniLm`] overrides that with dynamic padding (to the longest text of a batch)
//! and the model's own `max_seq_length` (256).
//!
//! Determinism: inference runs on the CPU in `f32`. candle's matrix products split work over
//! output blocks only, so every value is reduced in the same order whatever the thread count,
//! and the same batch always gives the same bits. A text embedded in a batch with longer
//! texts sees padding that the mask removes, so it agrees with the text embedded alone to
//! rounding (about 1e-7), not bit for bit: callers that need bit-identical vectors (the
//! index cache) embed in a fixed batch order.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config};
use serde::Deserialize;
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

use super::vectors::{Embeddings, VectorsError};

/// Texts per forward pass in [`MiniLm::embed`].
pub const BATCH_SIZE: usize = 64;

/// The files of the model folder, in the order they enter the model digest.
const FILES: [&str; 5] = [
    "config.json",
    "model.safetensors",
    "tokenizer.json",
    "sentence_bert_config.json",
    "pooling_config.json",
];

/// An error loading or running the embedder.
#[derive(Debug, thiserror::Error)]
pub enum EmbedError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: {reason}")]
    Config { path: PathBuf, reason: String },
    #[error("tokenizer: {0}")]
    Tokenizer(String),
    #[error("model: {0}")]
    Model(#[from] candle_core::Error),
    #[error(transparent)]
    Vectors(#[from] VectorsError),
}

/// `sentence_bert_config.json`.
#[derive(Debug, Deserialize)]
struct SentenceConfig {
    max_seq_length: usize,
}

/// `pooling_config.json`: only mean pooling is supported.
#[derive(Debug, Deserialize)]
struct PoolingConfig {
    word_embedding_dimension: usize,
    pooling_mode_mean_tokens: bool,
    #[serde(default)]
    pooling_mode_cls_token: bool,
    #[serde(default)]
    pooling_mode_max_tokens: bool,
}

/// The MiniLM sentence embedder.
pub struct MiniLm {
    model: BertModel,
    tokenizer: Tokenizer,
    device: Device,
    dim: usize,
    max_seq_length: usize,
    digest: String,
}

impl fmt::Debug for MiniLm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("MiniLm")
            .field("dim", &self.dim)
            .field("max_seq_length", &self.max_seq_length)
            .field("digest", &self.digest)
            .finish_non_exhaustive()
    }
}

impl MiniLm {
    /// Loads the model folder `dir` (`<models>/minilm`).
    pub fn load(dir: &Path) -> Result<Self, EmbedError> {
        let mut hasher = same_schemas::digest::Sha256Hex::new();
        let mut bytes = Vec::with_capacity(FILES.len());
        for name in FILES {
            let path = dir.join(name);
            let data = fs::read(&path).map_err(|source| EmbedError::Io {
                path: path.clone(),
                source,
            })?;
            hasher.update(name.as_bytes());
            hasher.update((data.len() as u64).to_le_bytes());
            hasher.update(&data);
            bytes.push((path, data));
        }
        let digest = hasher.finish();
        let [config, weights, tokenizer, sentence, pooling] =
            <[(PathBuf, Vec<u8>); 5]>::try_from(bytes).map_err(|_| EmbedError::Config {
                path: dir.to_owned(),
                reason: "model folder files".into(),
            })?;
        let config: Config = json(&config)?;
        let sentence: SentenceConfig = json(&sentence)?;
        let pooling_path = pooling.0.clone();
        let pooling: PoolingConfig = json(&pooling)?;
        if !pooling.pooling_mode_mean_tokens
            || pooling.pooling_mode_cls_token
            || pooling.pooling_mode_max_tokens
        {
            return Err(EmbedError::Config {
                path: pooling_path,
                reason: "only mean pooling is supported".into(),
            });
        }
        if pooling.word_embedding_dimension != config.hidden_size {
            return Err(EmbedError::Config {
                path: pooling_path,
                reason: format!(
                    "word_embedding_dimension {} differs from hidden_size {}",
                    pooling.word_embedding_dimension, config.hidden_size
                ),
            });
        }
        let tokenizer = Tokenizer::from_bytes(&tokenizer.1).map_err(|e| EmbedError::Config {
            path: tokenizer.0,
            reason: e.to_string(),
        })?;
        let device = Device::Cpu;
        let vb = VarBuilder::from_buffered_safetensors(weights.1, DType::F32, &device)?;
        Self::from_parts(&config, vb, tokenizer, sentence.max_seq_length, digest)
    }

    /// An embedder from its parts: a BERT `config`, its `weights`, a tokenizer (whose padding
    /// is replaced by dynamic padding and whose truncation by `max_seq_length`), and a
    /// `digest` that identifies the model for caches.
    pub fn from_parts(
        config: &Config,
        weights: VarBuilder,
        mut tokenizer: Tokenizer,
        max_seq_length: usize,
        digest: String,
    ) -> Result<Self, EmbedError> {
        if max_seq_length == 0 || max_seq_length > config.max_position_embeddings {
            return Err(EmbedError::Tokenizer(format!(
                "max_seq_length {max_seq_length} is not in 1..={}",
                config.max_position_embeddings
            )));
        }
        let padding = tokenizer.get_padding().cloned().unwrap_or_default();
        tokenizer.with_padding(Some(PaddingParams {
            strategy: PaddingStrategy::BatchLongest,
            pad_to_multiple_of: None,
            ..padding
        }));
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: max_seq_length,
                ..TruncationParams::default()
            }))
            .map_err(|e| EmbedError::Tokenizer(e.to_string()))?;
        let device = weights.device().clone();
        let model = BertModel::load(weights, config)?;
        Ok(Self {
            model,
            tokenizer,
            device,
            dim: config.hidden_size,
            max_seq_length,
            digest,
        })
    }

    /// The embedding dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The longest input in tokens, special tokens included; longer texts are truncated.
    pub fn max_seq_length(&self) -> usize {
        self.max_seq_length
    }

    /// SHA-256 (hex) of the model files, or the digest given to [`MiniLm::from_parts`].
    pub fn digest(&self) -> &str {
        &self.digest
    }

    /// The number of tokens `text` is encoded to (special tokens included, after
    /// truncation).
    pub fn token_count(&self, text: &str) -> Result<usize, EmbedError> {
        let enc = self
            .tokenizer
            .encode(text, true)
            .map_err(|e| EmbedError::Tokenizer(e.to_string()))?;
        Ok(enc.get_ids().len())
    }

    /// Unit-norm embeddings of `texts`, one row each, in order. Texts are batched
    /// [`BATCH_SIZE`] at a time in order of length (ties in input order), which cuts the
    /// padding a batch carries; the batches depend on the inputs only, so the same texts
    /// always give the same bits.
    pub fn embed(&self, texts: &[&str]) -> Result<Embeddings, EmbedError> {
        let mut order: Vec<usize> = (0..texts.len()).collect();
        order.sort_by_key(|&i| texts[i].len());
        let mut rows = vec![0.0f32; texts.len() * self.dim];
        for batch in order.chunks(BATCH_SIZE) {
            let batch_texts: Vec<&str> = batch.iter().map(|&i| texts[i]).collect();
            let vectors = self.embed_batch(&batch_texts)?;
            for (&i, v) in batch.iter().zip(vectors.rows()) {
                rows[i * self.dim..(i + 1) * self.dim].copy_from_slice(v);
            }
        }
        Ok(Embeddings::from_normalized(self.dim, rows)?)
    }

    /// One forward pass over `texts`, padded to the longest of them.
    fn embed_batch(&self, texts: &[&str]) -> Result<Embeddings, EmbedError> {
        let encodings = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| EmbedError::Tokenizer(e.to_string()))?;
        let n = encodings.len();
        let len = encodings.first().map_or(0, |e| e.get_ids().len());
        let mut ids = Vec::with_capacity(n * len);
        let mut mask = Vec::with_capacity(n * len);
        for e in &encodings {
            ids.extend_from_slice(e.get_ids());
            mask.extend_from_slice(e.get_attention_mask());
        }
        let ids = Tensor::from_vec(ids, (n, len), &self.device)?;
        let mask = Tensor::from_vec(mask, (n, len), &self.device)?;
        let types = ids.zeros_like()?;
        let hidden = self.model.forward(&ids, &types, Some(&mask))?;
        let mask = mask.to_dtype(DType::F32)?.unsqueeze(2)?;
        let summed = hidden.broadcast_mul(&mask)?.sum(1)?;
        // Never zero: every encoding holds at least its special tokens.
        let counts = mask.sum(1)?;
        let pooled = summed.broadcast_div(&counts)?;
        let data = pooled.flatten_all()?.to_vec1::<f32>()?;
        Ok(Embeddings::normalize(self.dim, data)?)
    }
}

fn json<T: for<'de> Deserialize<'de>>((path, bytes): &(PathBuf, Vec<u8>)) -> Result<T, EmbedError> {
    serde_json::from_slice(bytes).map_err(|source| EmbedError::Json {
        path: path.clone(),
        source,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use std::collections::HashMap;

    use candle_transformers::models::bert::HiddenAct;
    use tokenizers::models::wordpiece::WordPiece;
    use tokenizers::normalizers::bert::BertNormalizer;
    use tokenizers::pre_tokenizers::bert::BertPreTokenizer;
    use tokenizers::processors::bert::BertProcessing;

    use super::*;
    use crate::embed::vectors::dot;

    const WORDS: [&str; 16] = [
        "[PAD]", "[UNK]", "[CLS]", "[SEP]", "pain", "in", "the", "right", "left", "upper", "belly",
        "kidney", "liver", "leg", "swollen", "##s",
    ];

    fn tiny_config() -> Config {
        Config {
            vocab_size: WORDS.len(),
            hidden_size: 8,
            num_hidden_layers: 2,
            num_attention_heads: 2,
            intermediate_size: 16,
            hidden_act: HiddenAct::Gelu,
            max_position_embeddings: 16,
            type_vocab_size: 2,
            ..Config::default()
        }
    }

    /// Deterministic pseudo-random values in `[-0.5, 0.5)`.
    fn values(seed: usize, n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let x = ((seed * 7919 + i) as f64 * 12.9898).sin() * 43758.5453;
                (x - x.floor() - 0.5) as f32
            })
            .collect()
    }

    fn tiny_weights(c: &Config) -> VarBuilder<'static> {
        let (h, m) = (c.hidden_size, c.intermediate_size);
        let mut shapes: Vec<(String, Vec<usize>)> = vec![
            (
                "embeddings.word_embeddings.weight".into(),
                vec![c.vocab_size, h],
            ),
            (
                "embeddings.position_embeddings.weight".into(),
                vec![c.max_position_embeddings, h],
            ),
            (
                "embeddings.token_type_embeddings.weight".into(),
                vec![c.type_vocab_size, h],
            ),
            ("embeddings.LayerNorm.weight".into(), vec![h]),
            ("embeddings.LayerNorm.bias".into(), vec![h]),
        ];
        for l in 0..c.num_hidden_layers {
            let p = format!("encoder.layer.{l}.");
            for (name, shape) in [
                ("attention.self.query", (h, h)),
                ("attention.self.key", (h, h)),
                ("attention.self.value", (h, h)),
                ("attention.output.dense", (h, h)),
                ("intermediate.dense", (m, h)),
                ("output.dense", (h, m)),
            ] {
                shapes.push((format!("{p}{name}.weight"), vec![shape.0, shape.1]));
                shapes.push((format!("{p}{name}.bias"), vec![shape.0]));
            }
            for ln in ["attention.output.LayerNorm", "output.LayerNorm"] {
                shapes.push((format!("{p}{ln}.weight"), vec![h]));
                shapes.push((format!("{p}{ln}.bias"), vec![h]));
            }
        }
        let mut tensors = HashMap::new();
        for (seed, (name, shape)) in shapes.into_iter().enumerate() {
            let n = shape.iter().product();
            let data = if name.ends_with("LayerNorm.weight") {
                vec![1.0; n]
            } else {
                values(seed, n)
            };
            let t = Tensor::from_vec(data, shape, &Device::Cpu).expect("tensor");
            tensors.insert(name, t);
        }
        VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu)
    }

    fn tiny_tokenizer() -> Tokenizer {
        let vocab: [(String, u32); WORDS.len()] =
            std::array::from_fn(|i| (WORDS[i].to_owned(), i as u32));
        let model = WordPiece::builder()
            .vocab(vocab)
            .unk_token("[UNK]".into())
            .build()
            .expect("wordpiece");
        let mut t = Tokenizer::new(model);
        t.with_normalizer(Some(BertNormalizer::default()))
            .expect("normalizer");
        t.with_pre_tokenizer(Some(BertPreTokenizer));
        t.with_post_processor(Some(BertProcessing::new(
            ("[SEP]".into(), 3),
            ("[CLS]".into(), 2),
        )));
        t
    }

    /// A MiniLM-shaped embedder with tiny generated weights, for tests.
    pub(crate) fn tiny(max_seq_length: usize) -> MiniLm {
        let c = tiny_config();
        MiniLm::from_parts(
            &c,
            tiny_weights(&c),
            tiny_tokenizer(),
            max_seq_length,
            "tiny".into(),
        )
        .expect("tiny model")
    }

    #[test]
    fn vectors_are_unit_norm_and_deterministic() {
        let m = tiny(12);
        let texts = ["pain in the right upper belly", "swollen left leg", ""];
        let a = m.embed(&texts).expect("embed");
        let b = m.embed(&texts).expect("embed");
        assert_eq!(a.len(), 3);
        assert_eq!(a.dim(), 8);
        assert_eq!(a, b, "same inputs give the same bits");
        for r in a.rows() {
            assert!((dot(r, r) - 1.0).abs() < 1e-5);
        }
        assert_ne!(a.row(0), a.row(1));
    }

    #[test]
    fn padding_does_not_change_a_vector() {
        let m = tiny(12);
        let alone = m.embed(&["kidney pain"]).expect("embed");
        let batched = m
            .embed(&["kidney pain", "pain in the right upper belly left leg"])
            .expect("embed");
        for (x, y) in alone.row(0).iter().zip(batched.row(0)) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }

    #[test]
    fn long_texts_are_truncated_to_max_seq_length() {
        let m = tiny(6);
        let long = "pain ".repeat(50);
        assert_eq!(m.token_count(&long).expect("tokens"), 6);
        assert_eq!(m.token_count("liver").expect("tokens"), 3);
        assert_eq!(m.embed(&[long.as_str()]).expect("embed").len(), 1);
    }

    #[test]
    fn too_long_a_window_is_rejected() {
        let c = tiny_config();
        let err = MiniLm::from_parts(&c, tiny_weights(&c), tiny_tokenizer(), 17, "t".into());
        assert!(matches!(err, Err(EmbedError::Tokenizer(_))));
    }

    #[test]
    fn an_empty_batch_gives_no_rows() {
        let e = tiny(8).embed(&[]).expect("embed");
        assert!(e.is_empty());
        assert_eq!(e.dim(), 8);
    }
}
