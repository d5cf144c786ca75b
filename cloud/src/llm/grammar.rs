//! The token mask of a choice among whitelisted strings: which tokens may come next, at the
//! byte level, so that whatever the model prefers the output stays one of the options.
//!
//! A choice is a set of options, each followed by the same terminator (the JSON text up to
//! the next field, for example `","location":"`). The text emitted so far within the choice
//! is `p`; a token with bytes `b` is allowed when `p + b` is a prefix of `option +
//! terminator` for some option. Options contain no `"`, so the terminator ends every option
//! unambiguously, even where one option is a prefix of another.

use std::collections::BTreeMap;

/// The viable options of a choice and the bytes emitted within it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChoiceState {
    /// `option + terminator`, as bytes, for each option.
    targets: Vec<Vec<u8>>,
    /// The options (by index) still consistent with `emitted`.
    viable: Vec<usize>,
    emitted: Vec<u8>,
}

/// An error in a choice's definition.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GrammarError {
    #[error("a choice needs at least one option")]
    NoOptions,
    #[error("option `{0}` is empty or contains a quote, backslash or control character")]
    BadOption(String),
}

impl ChoiceState {
    /// A choice among `options`, each followed by `terminator`.
    pub fn new(options: &[String], terminator: &str) -> Result<Self, GrammarError> {
        if options.is_empty() {
            return Err(GrammarError::NoOptions);
        }
        if let Some(bad) = options
            .iter()
            .find(|o| o.is_empty() || o.chars().any(|c| c == '"' || c == '\\' || c.is_control()))
        {
            return Err(GrammarError::BadOption(bad.clone()));
        }
        Ok(Self {
            targets: options
                .iter()
                .map(|o| [o.as_bytes(), terminator.as_bytes()].concat())
                .collect(),
            viable: (0..options.len()).collect(),
            emitted: Vec::new(),
        })
    }

    /// Whether a token of bytes `b` may be emitted next.
    pub fn allows(&self, b: &[u8]) -> bool {
        !b.is_empty() && self.viable.iter().any(|&i| self.extends(i, b))
    }

    fn extends(&self, i: usize, b: &[u8]) -> bool {
        let p = self.emitted.len();
        self.targets[i]
            .get(p..p + b.len())
            .is_some_and(|next| next == b)
    }

    /// The possible next bytes (to pre-select candidate tokens by their first byte).
    pub fn next_bytes(&self) -> Vec<u8> {
        let p = self.emitted.len();
        let mut v: Vec<u8> = self
            .viable
            .iter()
            .filter_map(|&i| self.targets[i].get(p).copied())
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Emits the bytes of an allowed token; `false` (and no change) if it is not allowed.
    pub fn advance(&mut self, b: &[u8]) -> bool {
        if !self.allows(b) {
            return false;
        }
        self.viable.retain(|&i| {
            let p = self.emitted.len();
            self.targets[i]
                .get(p..p + b.len())
                .is_some_and(|next| next == b)
        });
        self.emitted.extend_from_slice(b);
        true
    }

    /// The option, once only one is viable.
    pub fn decided(&self) -> Option<usize> {
        match self.viable.as_slice() {
            [one] => Some(*one),
            _ => None,
        }
    }

    /// The rest of the decided option's text (and terminator) not yet emitted.
    pub fn remainder(&self) -> Option<&[u8]> {
        self.decided()
            .and_then(|i| self.targets[i].get(self.emitted.len()..))
    }
}

/// Token ids grouped by their first byte, for the candidate pre-selection of a mask.
#[derive(Debug, Clone)]
pub struct FirstByteIndex {
    by_first: BTreeMap<u8, Vec<u32>>,
}

impl FirstByteIndex {
    /// The index of a vocabulary's token bytes (`None` tokens are never candidates).
    pub fn new(token_bytes: &[Option<Vec<u8>>]) -> Self {
        let mut by_first: BTreeMap<u8, Vec<u32>> = BTreeMap::new();
        for (id, b) in token_bytes.iter().enumerate() {
            if let (Some(first), Ok(id)) = (b.as_ref().and_then(|b| b.first()), u32::try_from(id)) {
                by_first.entry(*first).or_default().push(id);
            }
        }
        Self { by_first }
    }

    /// The tokens allowed in `state`, ascending by id.
    pub fn allowed(&self, state: &ChoiceState, token_bytes: &[Option<Vec<u8>>]) -> Vec<u32> {
        let mut out: Vec<u32> = state
            .next_bytes()
            .iter()
            .filter_map(|b| self.by_first.get(b))
            .flatten()
            .copied()
            .filter(|&id| {
                token_bytes
                    .get(id as usize)
                    .and_then(Option::as_ref)
                    .is_some_and(|b| state.allows(b))
            })
            .collect();
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn only_prefixes_of_options_are_allowed() {
        let mut s = ChoiceState::new(&opts(&["kidney_left", "kidney_right", "liver"]), "\",")
            .expect("choice");
        assert!(s.allows(b"kid") && s.allows(b"l") && !s.allows(b"x") && !s.allows(b""));
        assert!(s.advance(b"kidney_"));
        assert_eq!(s.decided(), None);
        assert!(!s.allows(b"liver"));
        assert!(s.advance(b"r"));
        assert_eq!(s.decided(), Some(1));
        assert_eq!(s.remainder(), Some(&b"ight\","[..]));
        // A token may run into the terminator, never past it.
        assert!(s.allows(b"ight\""));
        assert!(!s.allows(b"ight\",\""));
        assert!(!s.advance(b"x"));
    }

    #[test]
    fn a_prefix_option_is_ended_by_the_terminator() {
        let mut s = ChoiceState::new(&opts(&["hip", "hip_joint"]), "\"").expect("choice");
        assert!(s.advance(b"hip"));
        assert_eq!(s.decided(), None);
        assert!(s.advance(b"\""));
        assert_eq!(s.decided(), Some(0));
        assert_eq!(s.remainder(), Some(&b""[..]));
    }

    #[test]
    fn bad_options_are_refused() {
        assert_eq!(ChoiceState::new(&[], "\""), Err(GrammarError::NoOptions));
        assert!(matches!(
            ChoiceState::new(&opts(&["a\"b"]), "\""),
            Err(GrammarError::BadOption(_))
        ));
    }

    #[test]
    fn the_index_preselects_by_first_byte() {
        let vocab: Vec<Option<Vec<u8>>> = vec![
            None,
            Some(b"k".to_vec()),
            Some(b"kid".to_vec()),
            Some(b"li".to_vec()),
            Some(b"ki".to_vec()),
            Some(b"x".to_vec()),
        ];
        let idx = FirstByteIndex::new(&vocab);
        let s = ChoiceState::new(&opts(&["kidney", "liver"]), "\"").expect("choice");
        assert_eq!(idx.allowed(&s, &vocab), [1, 2, 3, 4]);
    }
}
