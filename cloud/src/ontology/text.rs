//! Tokenisation shared by the lexicons and the normaliser.

/// One lowercase word of a text, with the clause it belongs to.
///
/// Clauses are separated by `.`, `,`, `;`, `:` and the like, so that a side word ("left") is
/// only attached to an organ of the same clause.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Token {
    pub text: String,
    pub clause: usize,
}

/// Splits `text` into lowercase ASCII-alphanumeric words. Other characters separate words;
/// clause punctuation also starts a new clause.
pub fn tokenize(text: &str) -> Vec<Token> {
    let mut tokens = Vec::new();
    let mut clause = 0;
    let mut word = String::new();
    let flush = |word: &mut String, tokens: &mut Vec<Token>, clause: usize| {
        if !word.is_empty() {
            tokens.push(Token {
                text: std::mem::take(word),
                clause,
            });
        }
    };
    for c in text.chars() {
        if c.is_ascii_alphanumeric() {
            word.push(c.to_ascii_lowercase());
        } else {
            flush(&mut word, &mut tokens, clause);
            if matches!(c, '.' | ',' | ';' | ':' | '(' | ')' | '?' | '!' | '\n') {
                clause += 1;
            }
        }
    }
    flush(&mut word, &mut tokens, clause);
    tokens
}

/// The words of `text`, lowercase, joined by single spaces: the canonical form used for
/// comparing and deduplicating texts.
pub fn canonical(text: &str) -> String {
    tokenize(text)
        .into_iter()
        .map(|t| t.text)
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_words_and_clauses() {
        let t = tokenize("Right-sided pain, worse after meals.");
        let words: Vec<&str> = t.iter().map(|t| t.text.as_str()).collect();
        assert_eq!(words, ["right", "sided", "pain", "worse", "after", "meals"]);
        assert_eq!(t[2].clause, 0);
        assert_eq!(t[3].clause, 1);
    }

    #[test]
    fn canonical_form_ignores_case_and_punctuation() {
        assert_eq!(
            canonical("  Upper  Abdominal-Pain! "),
            "upper abdominal pain"
        );
    }
}
