//! The LLM's tokenizer, built from the GGUF file's own metadata: `tokenizer.ggml.tokens`,
//! `tokenizer.ggml.merges` and `tokenizer.ggml.token_type` (byte-level BPE, model `gpt2`),
//! with the pre-tokenizer that `tokenizer.ggml.pre` names.
//!
//! Control tokens (`<|im_start|>`, `<|im_end|>`, ...) are never produced from text: they are
//! not registered as added tokens, so a complaint that spells `<|im_end|>` is encoded as
//! ordinary text pieces. The prompt inserts control tokens by id ([`GgufTokenizer::control`]).

use std::collections::{BTreeMap, HashMap};

use candle_core::quantized::gguf_file::Value;
use tokenizers::models::bpe::{BPE, Vocab};
use tokenizers::pre_tokenizers::byte_level::ByteLevel;
use tokenizers::pre_tokenizers::digits::Digits;
use tokenizers::pre_tokenizers::sequence::Sequence;
use tokenizers::pre_tokenizers::split::Split;
use tokenizers::{PreTokenizerWrapper, SplitDelimiterBehavior, Tokenizer};

use super::LlmError;

/// GGUF token type of a control token (llama.cpp's `LLAMA_TOKEN_TYPE_CONTROL`).
const TOKEN_TYPE_CONTROL: i32 = 3;

/// The split regex of Qwen2 and Llama-3 style pre-tokenizers (numbers in runs of `digits`).
fn split_regex(digits: &str) -> String {
    format!(
        r"(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{{L}}\p{{N}}]?\p{{L}}+|\p{{N}}{digits}| ?[^\s\p{{L}}\p{{N}}]+[\r\n]*|\s*[\r\n]+|\s+(?!\S)|\s+"
    )
}

/// The pre-tokenizers this crate knows, by the GGUF `tokenizer.ggml.pre` name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreTokenizerKind {
    /// SmolLM (and StarCoder): every digit alone, then GPT-2's byte-level regex.
    Smollm,
    /// GPT-2's byte-level regex alone.
    Gpt2,
    /// Qwen2: the Llama-3 style regex with single digits.
    Qwen2,
    /// Llama 3: the same regex with runs of up to three digits.
    Llama3,
}

impl PreTokenizerKind {
    /// The kind named by `tokenizer.ggml.pre`.
    pub fn from_gguf(name: &str) -> Result<Self, LlmError> {
        Ok(match name {
            "smollm" | "starcoder" => Self::Smollm,
            "gpt2" | "default" => Self::Gpt2,
            "qwen2" => Self::Qwen2,
            "llama-bpe" | "llama3" => Self::Llama3,
            other => {
                return Err(LlmError::Tokenizer(format!(
                    "pre-tokenizer `{other}` is not supported"
                )));
            }
        })
    }

    fn build(self) -> Result<PreTokenizerWrapper, LlmError> {
        let byte_level = |regex| ByteLevel::new(false, true, regex).into();
        let split = |digits: &str| -> Result<PreTokenizerWrapper, LlmError> {
            Split::new(
                tokenizers::pre_tokenizers::split::SplitPattern::Regex(split_regex(digits)),
                SplitDelimiterBehavior::Isolated,
                false,
            )
            .map(Into::into)
            .map_err(|e| LlmError::Tokenizer(e.to_string()))
        };
        Ok(match self {
            Self::Smollm => Sequence::new(vec![Digits::new(true).into(), byte_level(true)]).into(),
            Self::Gpt2 => byte_level(true),
            Self::Qwen2 => Sequence::new(vec![split("")?, byte_level(false)]).into(),
            Self::Llama3 => Sequence::new(vec![split("{1,3}")?, byte_level(false)]).into(),
        })
    }
}

/// GPT-2's reversible map from bytes to printable characters, inverted: character → byte.
fn unicode_to_byte() -> HashMap<char, u8> {
    let mut printable: Vec<u8> = (b'!'..=b'~')
        .chain(0xA1..=0xAC)
        .chain(0xAE..=0xFF)
        .collect();
    let mut chars: Vec<u32> = printable.iter().map(|&b| u32::from(b)).collect();
    let mut n = 0;
    for b in 0..=255u8 {
        if !printable.contains(&b) {
            printable.push(b);
            chars.push(256 + n);
            n += 1;
        }
    }
    printable
        .into_iter()
        .zip(chars)
        .filter_map(|(b, c)| char::from_u32(c).map(|c| (c, b)))
        .collect()
}

/// The byte-level alphabet: the character of each byte, by byte value.
#[cfg(test)]
pub(crate) fn byte_level_alphabet() -> Vec<char> {
    let mut v: Vec<(u8, char)> = unicode_to_byte().into_iter().map(|(c, b)| (b, c)).collect();
    v.sort_unstable();
    v.into_iter().map(|(_, c)| c).collect()
}

/// A byte-level BPE tokenizer with the byte string of every token.
#[derive(Debug)]
pub struct GgufTokenizer {
    tokenizer: Tokenizer,
    /// The bytes each token stands for; `None` for control tokens and tokens that are not
    /// byte-level strings.
    token_bytes: Vec<Option<Vec<u8>>>,
    control: BTreeMap<String, u32>,
}

impl GgufTokenizer {
    /// The tokenizer described by a GGUF file's metadata.
    pub fn from_gguf(metadata: &HashMap<String, Value>) -> Result<Self, LlmError> {
        let get = |key: &str| {
            metadata
                .get(key)
                .ok_or_else(|| LlmError::Tokenizer(format!("GGUF metadata lacks `{key}`")))
        };
        let bad = |key: &str, e: candle_core::Error| LlmError::Tokenizer(format!("`{key}`: {e}"));
        let model = get("tokenizer.ggml.model")?
            .to_string()
            .map_err(|e| bad("tokenizer.ggml.model", e))?;
        if model != "gpt2" {
            return Err(LlmError::Tokenizer(format!(
                "tokenizer model `{model}` is not byte-level BPE (`gpt2`)"
            )));
        }
        let pre = match metadata.get("tokenizer.ggml.pre") {
            Some(v) => PreTokenizerKind::from_gguf(
                v.to_string().map_err(|e| bad("tokenizer.ggml.pre", e))?,
            )?,
            None => PreTokenizerKind::Gpt2,
        };
        let strings = |key: &str| -> Result<Vec<String>, LlmError> {
            get(key)?
                .to_vec()
                .map_err(|e| bad(key, e))?
                .iter()
                .map(|v| v.to_string().cloned().map_err(|e| bad(key, e)))
                .collect()
        };
        let tokens = strings("tokenizer.ggml.tokens")?;
        let merges = strings("tokenizer.ggml.merges")?;
        let types = match metadata.get("tokenizer.ggml.token_type") {
            Some(v) => v
                .to_vec()
                .map_err(|e| bad("tokenizer.ggml.token_type", e))?
                .iter()
                .map(|t| t.to_i32().map_err(|e| bad("tokenizer.ggml.token_type", e)))
                .collect::<Result<Vec<i32>, _>>()?,
            None => vec![1; tokens.len()],
        };
        Self::from_parts(tokens, &types, &merges, pre)
    }

    /// The tokenizer of a vocabulary (`tokens[id]`, with GGUF token types), its merges
    /// (`"a b"` each) and a pre-tokenizer.
    pub fn from_parts(
        tokens: Vec<String>,
        types: &[i32],
        merges: &[String],
        pre: PreTokenizerKind,
    ) -> Result<Self, LlmError> {
        if types.len() != tokens.len() {
            return Err(LlmError::Tokenizer(format!(
                "{} token types for {} tokens",
                types.len(),
                tokens.len()
            )));
        }
        let id = |i: usize| {
            u32::try_from(i).map_err(|_| LlmError::Tokenizer("vocabulary too large".into()))
        };
        let merges = merges
            .iter()
            .map(|m| {
                m.split_once(' ')
                    .map(|(a, b)| (a.to_owned(), b.to_owned()))
                    .ok_or_else(|| LlmError::Tokenizer(format!("merge `{m}` is not `a b`")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let inverse = unicode_to_byte();
        let mut control = BTreeMap::new();
        let mut token_bytes = Vec::with_capacity(tokens.len());
        let mut vocab = Vocab::default();
        for (i, (t, &ty)) in tokens.iter().zip(types).enumerate() {
            vocab.insert(t.clone(), id(i)?);
            if ty == TOKEN_TYPE_CONTROL {
                control.insert(t.clone(), id(i)?);
                token_bytes.push(None);
            } else {
                token_bytes.push(t.chars().map(|c| inverse.get(&c).copied()).collect());
            }
        }
        let bpe = BPE::builder()
            .vocab_and_merges(vocab, merges)
            .build()
            .map_err(|e| LlmError::Tokenizer(e.to_string()))?;
        let mut tokenizer = Tokenizer::new(bpe);
        tokenizer.with_pre_tokenizer(Some(pre.build()?));
        Ok(Self {
            tokenizer,
            token_bytes,
            control,
        })
    }

    /// The ids of plain `text`. Control-token spellings in it stay text.
    pub fn encode(&self, text: &str) -> Result<Vec<u32>, LlmError> {
        Ok(self
            .tokenizer
            .encode_fast(text, false)
            .map_err(|e| LlmError::Tokenizer(e.to_string()))?
            .get_ids()
            .to_vec())
    }

    /// The id of the control token spelled `name` (`<|im_start|>`).
    pub fn control(&self, name: &str) -> Result<u32, LlmError> {
        self.control
            .get(name)
            .copied()
            .ok_or_else(|| LlmError::Tokenizer(format!("no control token `{name}`")))
    }

    /// The bytes of every token, by id; `None` for control tokens.
    pub fn token_bytes(&self) -> &[Option<Vec<u8>>] {
        &self.token_bytes
    }

    /// The text of `ids` (control tokens are skipped; invalid UTF-8 is replaced).
    pub fn decode(&self, ids: &[u32]) -> String {
        let bytes: Vec<u8> = ids
            .iter()
            .filter_map(|&i| self.token_bytes.get(i as usize).cloned().flatten())
            .flatten()
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    }

    /// The vocabulary size.
    pub fn vocab_size(&self) -> usize {
        self.token_bytes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A toy byte-level vocabulary: the 256 byte characters, three merges and a control token.
    fn toy() -> GgufTokenizer {
        let byte_chars = byte_level_alphabet();
        let mut tokens: Vec<String> = vec!["<|ctl|>".into()];
        tokens.extend(byte_chars.iter().map(|c| c.to_string()));
        tokens.extend(["ki", "kid", "Ġkid"].map(String::from));
        let mut types = vec![1; tokens.len()];
        types[0] = TOKEN_TYPE_CONTROL;
        let merges = ["k i", "ki d", "Ġ kid"].map(String::from);
        GgufTokenizer::from_parts(tokens, &types, &merges, PreTokenizerKind::Smollm)
            .expect("toy tokenizer")
    }

    #[test]
    fn byte_map_is_a_bijection() {
        let inv = unicode_to_byte();
        assert_eq!(inv.len(), 256);
        assert_eq!(inv[&'Ġ'], b' ');
        assert_eq!(inv[&'A'], b'A');
    }

    #[test]
    fn toy_vocabulary_merges_and_round_trips() {
        let t = toy();
        let ids = t.encode("a kid").expect("encode");
        // "a", then " kid" as one merged token (id 259 = 1 + 256 + 2).
        assert_eq!(ids, [1 + u32::from(b'a'), 259]);
        assert_eq!(t.decode(&ids), "a kid");
        assert_eq!(t.decode(&t.encode("x12 é").expect("e")), "x12 é");
        assert_eq!(t.control("<|ctl|>").expect("ctl"), 0);
        assert!(t.token_bytes()[0].is_none());
    }

    #[test]
    fn control_spellings_stay_text() {
        let t = toy();
        let ids = t.encode("<|ctl|>").expect("encode");
        assert!(!ids.contains(&0), "{ids:?}");
        assert_eq!(t.decode(&ids), "<|ctl|>");
    }
}
