//! A phrase lexicon: finds the longest known phrases in a token sequence.

use std::collections::BTreeMap;

use super::text::Token;

/// How a phrase matches a token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchRule {
    /// Every word equals the phrase's word.
    Exact,
    /// A one-word combining form (`hepat`) that matches words starting with it
    /// (`hepatomegaly`, `hepatitis`).
    Stem,
}

/// A match of a phrase: token range `[start, end)` and the phrase's payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Match<'a, T> {
    pub start: usize,
    pub end: usize,
    pub payload: &'a T,
}

/// Phrases (sequences of lowercase words) with payloads.
#[derive(Debug, Clone)]
pub struct Lexicon<T> {
    /// Exact phrases by first word: (remaining words, payload index).
    exact: BTreeMap<String, Vec<(Vec<String>, usize)>>,
    /// Stems with payload index, longest first.
    stems: Vec<(String, usize)>,
    payloads: Vec<T>,
}

impl<T> Default for Lexicon<T> {
    fn default() -> Self {
        Self {
            exact: BTreeMap::new(),
            stems: Vec::new(),
            payloads: Vec::new(),
        }
    }
}

impl<T> Lexicon<T> {
    /// Adds `phrase` (words separated by spaces, already lowercase) with its payload. Returns
    /// `false` and adds nothing when the phrase has no words, or a stem has more than one.
    pub fn insert(&mut self, phrase: &str, rule: MatchRule, payload: T) -> bool {
        let words: Vec<String> = phrase.split_whitespace().map(str::to_owned).collect();
        let Some((first, rest)) = words.split_first() else {
            return false;
        };
        let index = self.payloads.len();
        match rule {
            MatchRule::Exact => {
                self.exact
                    .entry(first.clone())
                    .or_default()
                    .push((rest.to_vec(), index));
            }
            MatchRule::Stem if rest.is_empty() => {
                self.stems.push((first.clone(), index));
                self.stems
                    .sort_by(|a, b| b.0.len().cmp(&a.0.len()).then(a.0.cmp(&b.0)));
            }
            MatchRule::Stem => return false,
        }
        self.payloads.push(payload);
        true
    }

    /// Non-overlapping matches, scanning left to right and taking the longest phrase at each
    /// position. Exact phrases win over stems of the same length.
    pub fn find<'a>(&'a self, tokens: &[Token]) -> Vec<Match<'a, T>> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < tokens.len() {
            match self.longest_at(tokens, i) {
                Some((end, index)) => {
                    out.push(Match {
                        start: i,
                        end,
                        payload: &self.payloads[index],
                    });
                    i = end;
                }
                None => i += 1,
            }
        }
        out
    }

    fn longest_at(&self, tokens: &[Token], i: usize) -> Option<(usize, usize)> {
        let word = &tokens[i].text;
        let mut best: Option<(usize, usize)> = None;
        for (rest, index) in self.exact.get(word).into_iter().flatten() {
            let end = i + 1 + rest.len();
            let fits = end <= tokens.len()
                && rest
                    .iter()
                    .zip(&tokens[i + 1..end])
                    .all(|(w, t)| *w == t.text);
            if fits && best.is_none_or(|(e, _)| end > e) {
                best = Some((end, *index));
            }
        }
        if best.is_none() {
            best = self
                .stems
                .iter()
                .find(|(stem, _)| word.len() > stem.len() && word.starts_with(stem.as_str()))
                .map(|(_, index)| (i + 1, *index));
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::super::text::tokenize;
    use super::*;

    #[test]
    fn longest_exact_phrase_wins_and_stems_match_prefixes() {
        let mut lex = Lexicon::default();
        assert!(lex.insert("bile duct", MatchRule::Exact, "bile_duct"));
        assert!(lex.insert("common bile duct", MatchRule::Exact, "cbd"));
        assert!(lex.insert("hepat", MatchRule::Stem, "liver"));
        assert!(!lex.insert("two words", MatchRule::Stem, "x"));
        assert!(!lex.insert("  ", MatchRule::Exact, "x"));
        let found = lex.find(&tokenize(
            "dilated common bile duct and hepatomegaly; hepat",
        ));
        let got: Vec<(usize, &str)> = found.iter().map(|m| (m.start, *m.payload)).collect();
        assert_eq!(got, [(1, "cbd"), (5, "liver")]);
    }
}
