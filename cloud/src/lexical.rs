//! The lexical baseline: Okapi BM25 over the same unit texts the dense index embeds.
//!
//! Terms are the lowercase alphanumeric words of [`crate::ontology::text::tokenize`]; no
//! stemming and no stop list (BM25's inverse document frequency discounts common words).

use std::collections::BTreeMap;

use crate::index::Hit;
use crate::ontology::text::tokenize;

/// BM25's free parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bm25Params {
    /// Term-frequency saturation.
    pub k1: f64,
    /// Length normalisation, in `[0, 1]`.
    pub b: f64,
}

impl Default for Bm25Params {
    /// The textbook values `k1 = 1.2`, `b = 0.75` (Manning, Raghavan & Schütze, *Introduction
    /// to Information Retrieval*, §11.4.3).
    fn default() -> Self {
        Self { k1: 1.2, b: 0.75 }
    }
}

/// A BM25 index over a list of documents.
#[derive(Debug, Clone)]
pub struct Bm25 {
    params: Bm25Params,
    /// term → (document, term frequency), documents ascending.
    postings: BTreeMap<String, Vec<(usize, u32)>>,
    doc_len: Vec<u32>,
    avg_len: f64,
}

impl Bm25 {
    /// Indexes `docs`, with the default parameters.
    pub fn new<'a>(docs: impl IntoIterator<Item = &'a str>) -> Self {
        Self::with_params(docs, Bm25Params::default())
    }

    /// Indexes `docs` with `params`.
    pub fn with_params<'a>(docs: impl IntoIterator<Item = &'a str>, params: Bm25Params) -> Self {
        let mut postings: BTreeMap<String, Vec<(usize, u32)>> = BTreeMap::new();
        let mut doc_len = Vec::new();
        for (d, text) in docs.into_iter().enumerate() {
            let tokens = tokenize(text);
            doc_len.push(tokens.len() as u32);
            let mut tf: BTreeMap<String, u32> = BTreeMap::new();
            for t in tokens {
                *tf.entry(t.text).or_default() += 1;
            }
            for (term, n) in tf {
                postings.entry(term).or_default().push((d, n));
            }
        }
        let total: u64 = doc_len.iter().map(|&l| u64::from(l)).sum();
        let avg_len = if doc_len.is_empty() {
            0.0
        } else {
            total as f64 / doc_len.len() as f64
        };
        Self {
            params,
            postings,
            doc_len,
            avg_len,
        }
    }

    /// The number of documents.
    pub fn len(&self) -> usize {
        self.doc_len.len()
    }

    /// Whether there are no documents.
    pub fn is_empty(&self) -> bool {
        self.doc_len.is_empty()
    }

    /// The `k` best-scoring documents for `query`, best first (ties by document); documents
    /// sharing no term with the query are never returned.
    pub fn search(&self, query: &str, k: usize) -> Vec<Hit> {
        let n = self.doc_len.len() as f64;
        let Bm25Params { k1, b } = self.params;
        let mut terms: Vec<String> = tokenize(query).into_iter().map(|t| t.text).collect();
        terms.sort();
        terms.dedup();
        let mut scores: BTreeMap<usize, f64> = BTreeMap::new();
        for term in &terms {
            let Some(list) = self.postings.get(term) else {
                continue;
            };
            let df = list.len() as f64;
            let idf = ((n - df + 0.5) / (df + 0.5) + 1.0).ln();
            for &(d, tf) in list {
                let tf = f64::from(tf);
                let norm = 1.0 - b + b * f64::from(self.doc_len[d]) / self.avg_len.max(1e-9);
                *scores.entry(d).or_default() += idf * tf * (k1 + 1.0) / (tf + k1 * norm);
            }
        }
        let mut hits: Vec<Hit> = scores
            .into_iter()
            .map(|(row, s)| Hit {
                row,
                score: s as f32,
            })
            .collect();
        hits.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.row.cmp(&b.row)));
        hits.truncate(k);
        hits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_by_rare_shared_terms() {
        let docs = [
            "pain in the abdomen",
            "pain in the right flank",
            "blood in the urine",
            "swelling of the leg",
        ];
        let bm = Bm25::new(docs);
        assert_eq!(bm.len(), 4);
        let hits = bm.search("Flank PAIN!", 10);
        assert_eq!(hits[0].row, 1);
        assert_eq!(hits.len(), 2, "only documents sharing a term");
        assert!(hits[0].score > hits[1].score);
        assert_eq!(bm.search("urine", 1)[0].row, 2);
        assert!(bm.search("xyzzy", 5).is_empty());
        assert!(bm.search("", 5).is_empty());
    }

    #[test]
    fn idf_and_length_normalisation_follow_the_formula() {
        let bm = Bm25::new(["a b", "a c c c"]);
        let hits = bm.search("c", 2);
        // idf = ln((2 - 1 + 0.5) / (1 + 0.5) + 1) = ln 2; tf = 3, len 4, avg 3.
        let norm = 1.0 - 0.75 + 0.75 * 4.0 / 3.0;
        let expected = 2f64.ln() * 3.0 * 2.2 / (3.0 + 1.2 * norm);
        assert_eq!(hits.len(), 1);
        assert!((f64::from(hits[0].score) - expected).abs() < 1e-6);
    }

    #[test]
    fn an_empty_index_finds_nothing() {
        let bm = Bm25::new(std::iter::empty());
        assert!(bm.is_empty());
        assert!(bm.search("pain", 3).is_empty());
    }
}
