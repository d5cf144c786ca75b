//! Grammar-constrained greedy decoding of a flat JSON object of string fields, each a choice
//! among whitelisted values: `{"organ":"…","location":"…","task":"…"}`.
//!
//! At every step the logits are masked to the tokens the [`ChoiceState`] allows and the
//! arg-max is taken (ties to the lower id), so the output is deterministic and can only be
//! one of the options. Text the grammar fixes (the JSON punctuation and field names, and the
//! rest of an option once only one fits what was emitted) is not sampled: it is tokenised
//! and fed to the model in one batch. The probability of a choice is the product of the
//! masked softmax probabilities of its sampled tokens: the constrained model's own
//! confidence in it.

use std::time::{Duration, Instant};

use super::LlmError;
use super::grammar::{ChoiceState, FirstByteIndex};
use super::tokenizer::GgufTokenizer;

/// A causal language model with a growing context.
pub trait LanguageModel {
    /// Appends `tokens` to the context and returns the logits of the next token (one per
    /// vocabulary entry).
    fn feed(&mut self, tokens: &[u32]) -> Result<Vec<f32>, LlmError>;
}

/// One field of the object: its name (a JSON key without quotes or escapes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldName(pub &'static str);

/// The value chosen for one field.
#[derive(Debug, Clone, PartialEq)]
pub struct Chosen {
    /// The index of the chosen option.
    pub index: usize,
    pub value: String,
    /// The masked probability of the chosen value, in `(0, 1]`.
    pub probability: f64,
}

/// A decoded object and what decoding it cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// The JSON text generated (the object).
    pub text: String,
    /// One choice per field, in field order.
    pub choices: Vec<Chosen>,
    pub timings: DecodeTimings,
}

/// Token counts and wall times of a decode.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DecodeTimings {
    /// Tokens of the prompt (with the object's opening text).
    pub prompt_tokens: usize,
    /// Tokens picked by arg-max under the mask.
    pub sampled_tokens: usize,
    /// Tokens fixed by the grammar and fed in batches.
    pub forced_tokens: usize,
    /// The prompt's forward pass.
    pub prefill: Duration,
    /// Everything after it.
    pub decode: Duration,
}

/// Decodes JSON objects over one tokenizer's vocabulary.
#[derive(Debug)]
pub struct ConstrainedDecoder<'t> {
    tokenizer: &'t GgufTokenizer,
    index: FirstByteIndex,
}

impl<'t> ConstrainedDecoder<'t> {
    pub fn new(tokenizer: &'t GgufTokenizer) -> Self {
        Self {
            index: FirstByteIndex::new(tokenizer.token_bytes()),
            tokenizer,
        }
    }

    /// Decodes the object of `fields` after `prompt`. The options of field `i` are given by
    /// `options(i, values chosen so far)`. Fails with [`LlmError::OverTime`] once `deadline`
    /// has passed (checked after every forward pass).
    pub fn decode_object(
        &self,
        lm: &mut dyn LanguageModel,
        prompt: &[u32],
        fields: &[FieldName],
        mut options: impl FnMut(usize, &[Chosen]) -> Vec<String>,
        deadline: Option<(Instant, Duration)>,
    ) -> Result<Decoded, LlmError> {
        let Some(first) = fields.first() else {
            return Err(LlmError::Grammar("an object needs a field".into()));
        };
        let started = Instant::now();
        let check = || match deadline {
            Some((at, budget)) if Instant::now() > at => Err(LlmError::OverTime {
                elapsed: started.elapsed(),
                budget,
            }),
            _ => Ok(()),
        };
        let open = format!("{{\"{}\":\"", first.0);
        let mut context = prompt.to_vec();
        context.extend(self.tokenizer.encode(&open)?);
        let mut timings = DecodeTimings {
            prompt_tokens: context.len(),
            ..DecodeTimings::default()
        };
        let mut logits = lm.feed(&context)?;
        timings.prefill = started.elapsed();
        check()?;
        let mut text = open.into_bytes();
        let mut choices: Vec<Chosen> = Vec::new();
        for (i, _) in fields.iter().enumerate() {
            let opts = options(i, &choices);
            let last = i + 1 == fields.len();
            let terminator = match fields.get(i + 1) {
                Some(next) => format!("\",\"{}\":\"", next.0),
                None => "\"}".to_owned(),
            };
            let mut state = ChoiceState::new(&opts, &terminator)
                .map_err(|e| LlmError::Grammar(e.to_string()))?;
            let mut probability = 1.0;
            let mut pending: Vec<u32> = Vec::new();
            let index = loop {
                if let (Some(index), Some(rest)) = (state.decided(), state.remainder()) {
                    let rest = rest.to_vec();
                    text.extend_from_slice(&rest);
                    if !last {
                        let forced = self.tokenizer.encode(&String::from_utf8_lossy(&rest))?;
                        timings.forced_tokens += forced.len();
                        pending.extend(forced);
                        logits = lm.feed(&pending)?;
                        check()?;
                    }
                    break index;
                }
                if !pending.is_empty() {
                    logits = lm.feed(&pending)?;
                    pending.clear();
                    check()?;
                }
                let allowed = self.index.allowed(&state, self.tokenizer.token_bytes());
                let (token, p) = masked_argmax(&logits, &allowed)?;
                let bytes = self
                    .tokenizer
                    .token_bytes()
                    .get(token as usize)
                    .and_then(Option::as_ref)
                    .ok_or_else(|| LlmError::Grammar(format!("token {token} has no bytes")))?;
                if !state.advance(bytes) {
                    return Err(LlmError::Grammar(format!("token {token} left the grammar")));
                }
                text.extend_from_slice(bytes);
                probability *= p;
                timings.sampled_tokens += 1;
                pending.push(token);
            };
            choices.push(Chosen {
                index,
                value: opts.get(index).cloned().unwrap_or_default(),
                probability,
            });
        }
        timings.decode = started.elapsed().saturating_sub(timings.prefill);
        Ok(Decoded {
            text: String::from_utf8_lossy(&text).into_owned(),
            choices,
            timings,
        })
    }
}

/// The arg-max of `logits` over `allowed` (ties to the lower id) and its softmax
/// probability among the allowed tokens.
pub fn masked_argmax(logits: &[f32], allowed: &[u32]) -> Result<(u32, f64), LlmError> {
    let value = |id: u32| logits.get(id as usize).map(|&l| f64::from(l));
    let mut best: Option<(u32, f64)> = None;
    for &id in allowed {
        let Some(l) = value(id).filter(|l| l.is_finite()) else {
            continue;
        };
        if best.is_none_or(|(_, b)| l > b) {
            best = Some((id, l));
        }
    }
    let (id, max) =
        best.ok_or_else(|| LlmError::Grammar("no allowed token has a finite logit".into()))?;
    let total: f64 = allowed
        .iter()
        .filter_map(|&i| value(i))
        .filter(|l| l.is_finite())
        .map(|l| (l - max).exp())
        .sum();
    Ok((id, 1.0 / total))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::tokenizer::{PreTokenizerKind, byte_level_alphabet};

    /// A byte-level toy vocabulary: the printable ASCII bytes and a few merged tokens.
    fn toy() -> GgufTokenizer {
        let mut tokens: Vec<String> = vec!["<|end|>".into()];
        tokens.extend(byte_level_alphabet().iter().map(char::to_string));
        tokens.extend(
            [
                "li", "ve", "ver", "liver", "\",", "\",\"", "wh", "ol", "ole",
            ]
            .map(String::from),
        );
        let mut types = vec![1; tokens.len()];
        types[0] = 3;
        let merges = [
            "l i", "v e", "ve r", "li ver", "\" ,", "\", \"", "w h", "o l", "ol e",
        ]
        .map(String::from);
        GgufTokenizer::from_parts(tokens, &types, &merges, PreTokenizerKind::Gpt2)
            .expect("toy tokenizer")
    }

    /// A deterministic toy model: prefers the token whose id is `favourite` at every step,
    /// the others by descending id.
    struct Toy {
        vocab: usize,
        favourite: u32,
        fed: Vec<u32>,
    }

    impl LanguageModel for Toy {
        fn feed(&mut self, tokens: &[u32]) -> Result<Vec<f32>, LlmError> {
            self.fed.extend_from_slice(tokens);
            Ok((0..self.vocab)
                .map(|i| {
                    if i as u32 == self.favourite {
                        10.0
                    } else {
                        i as f32 * 1e-3
                    }
                })
                .collect())
        }
    }

    #[test]
    fn decodes_only_whitelisted_values_whatever_the_model_prefers() {
        let tok = toy();
        let dec = ConstrainedDecoder::new(&tok);
        let prompt = tok.encode("Q: ").expect("prompt");
        // The model would love to write `x` everywhere.
        let x = tok.encode("x").expect("x")[0];
        let mut lm = Toy {
            vocab: tok.vocab_size(),
            favourite: x,
            fed: Vec::new(),
        };
        let fields = [FieldName("organ"), FieldName("location")];
        let out = dec
            .decode_object(
                &mut lm,
                &prompt,
                &fields,
                |i, chosen| match i {
                    0 => vec!["liver".into(), "lung".into()],
                    _ => {
                        assert_eq!(chosen.len(), 1);
                        vec!["whole".into(), "hilum".into()]
                    }
                },
                None,
            )
            .expect("decoded");
        let v: serde_json::Value = serde_json::from_str(&out.text).expect("JSON");
        assert!(["liver", "lung"].contains(&v["organ"].as_str().expect("organ")));
        assert!(["whole", "hilum"].contains(&v["location"].as_str().expect("location")));
        assert_eq!(out.choices.len(), 2);
        assert!(
            out.choices
                .iter()
                .all(|c| c.probability > 0.0 && c.probability <= 1.0)
        );
        assert!(out.timings.sampled_tokens >= 2);
        assert_eq!(tok.decode(&lm.fed[..prompt.len()]), "Q: ");
    }

    #[test]
    fn a_favoured_option_token_wins_and_the_rest_is_forced() {
        let tok = toy();
        let dec = ConstrainedDecoder::new(&tok);
        let liver = tok.encode("liver").expect("liver");
        assert_eq!(liver.len(), 1);
        let mut lm = Toy {
            vocab: tok.vocab_size(),
            favourite: liver[0],
            fed: Vec::new(),
        };
        let out = dec
            .decode_object(
                &mut lm,
                &[],
                &[FieldName("organ")],
                |_, _| vec!["liver".into(), "lung".into(), "lymph".into()],
                None,
            )
            .expect("decoded");
        assert_eq!(out.text, r#"{"organ":"liver"}"#);
        assert_eq!(out.choices[0].index, 0);
        assert_eq!(out.timings.sampled_tokens, 1);
        assert!(out.choices[0].probability > 0.99);
    }

    #[test]
    fn the_deadline_is_a_typed_error() {
        let tok = toy();
        let dec = ConstrainedDecoder::new(&tok);
        let mut lm = Toy {
            vocab: tok.vocab_size(),
            favourite: 0,
            fed: Vec::new(),
        };
        let past = Instant::now().checked_sub(Duration::from_millis(5));
        let r = dec.decode_object(
            &mut lm,
            &[],
            &[FieldName("organ")],
            |_, _| vec!["liver".into(), "lung".into()],
            past.map(|at| (at, Duration::ZERO)),
        );
        assert!(matches!(r, Err(LlmError::OverTime { .. })));
    }

    #[test]
    fn masked_argmax_ignores_disallowed_tokens() {
        let logits = [5.0, 1.0, 1.0, f32::NAN];
        let (id, p) = masked_argmax(&logits, &[1, 2, 3]).expect("pick");
        assert_eq!(id, 1, "ties go to the lower id; NaN is skipped");
        assert!((p - 0.5).abs() < 1e-12);
        assert!(masked_argmax(&logits, &[]).is_err());
    }
}
