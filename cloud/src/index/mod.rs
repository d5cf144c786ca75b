//! Nearest-neighbour search over unit embeddings.
//!
//! - [`ExactIndex`]: exact inner-product search, a blocked matrix product in a fixed order;
//! - [`IvfIndex`]: an approximate inverted-file index (spherical k-means lists, probed
//!   best-first), for databases too large to scan per query;
//! - [`EmbeddingCache`]: the database's embedding matrix, computed once (with a progress bar)
//!   and cached on disk under a key of the model digest and the database content.
//!
//! All vectors are L2-normalised ([`Embeddings`]), so the inner product is the cosine
//! similarity. Results are ranked by score, ties by row, so they are deterministic.

mod cache;
mod exact;
mod ivf;

use std::cmp::Ordering;

pub use cache::{CacheLocation, EmbeddingCache, IndexError, unit_text};
pub use exact::ExactIndex;
pub use ivf::{IvfError, IvfIndex, IvfParams};

use crate::embed::Embeddings;

/// One search result: a row of the indexed matrix and its cosine similarity to the query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub row: usize,
    pub score: f32,
}

/// Best first: higher score, then lower row.
fn rank(a: &Hit, b: &Hit) -> Ordering {
    b.score.total_cmp(&a.score).then(a.row.cmp(&b.row))
}

/// A nearest-neighbour index over unit-norm vectors.
pub trait Search: std::fmt::Debug {
    /// The indexed vectors.
    fn vectors(&self) -> &Embeddings;

    /// The `k` rows most similar to each query, best first.
    fn search(&self, queries: &Embeddings, k: usize) -> Result<Vec<Vec<Hit>>, DimensionMismatch>;
}

/// Queries of one dimension were put to an index of another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("query dimension {query} differs from the index dimension {index}")]
pub struct DimensionMismatch {
    pub query: usize,
    pub index: usize,
}

impl DimensionMismatch {
    fn check(queries: &Embeddings, index: &Embeddings) -> Result<(), Self> {
        if queries.dim() == index.dim() {
            Ok(())
        } else {
            Err(Self {
                query: queries.dim(),
                index: index.dim(),
            })
        }
    }
}

/// Keeps the best `k` hits seen so far, in [`rank`] order.
#[derive(Debug)]
struct TopK {
    k: usize,
    hits: Vec<Hit>,
}

impl TopK {
    fn new(k: usize) -> Self {
        Self {
            k,
            hits: Vec::with_capacity(2 * k + 1),
        }
    }

    fn push(&mut self, hit: Hit) {
        if self.k == 0 {
            return;
        }
        if self.hits.len() == self.k
            && self
                .hits
                .last()
                .is_some_and(|w| rank(&hit, w) != Ordering::Less)
        {
            return;
        }
        let at = self
            .hits
            .partition_point(|h| rank(h, &hit) == Ordering::Less);
        self.hits.insert(at, hit);
        self.hits.truncate(self.k);
    }

    fn into_hits(self) -> Vec<Hit> {
        self.hits
    }
}

/// The fraction of the exact top-`k` rows that `approx` also returns, pooled over queries.
pub fn recall_at(exact: &[Vec<Hit>], approx: &[Vec<Hit>], k: usize) -> f64 {
    let mut found = 0usize;
    let mut total = 0usize;
    for (e, a) in exact.iter().zip(approx) {
        let truth: Vec<usize> = e.iter().take(k).map(|h| h.row).collect();
        total += truth.len();
        found += a.iter().take(k).filter(|h| truth.contains(&h.row)).count();
    }
    if total == 0 {
        1.0
    } else {
        found as f64 / total as f64
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Deterministic clustered unit vectors: `clusters` random centres with noise.
    pub(crate) fn clustered(n: usize, dim: usize, clusters: usize, seed: u64) -> Embeddings {
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32) - 0.5
        };
        let centres: Vec<f32> = (0..clusters * dim).map(|_| next()).collect();
        let mut data = Vec::with_capacity(n * dim);
        for i in 0..n {
            let c = &centres[(i % clusters) * dim..(i % clusters + 1) * dim];
            data.extend(c.iter().map(|x| x + 0.35 * next()));
        }
        Embeddings::normalize(dim, data).expect("finite")
    }

    #[test]
    fn top_k_keeps_the_best_in_order() {
        let mut t = TopK::new(3);
        for (row, score) in [(0, 0.1), (1, 0.9), (2, 0.5), (3, 0.9), (4, 0.7), (5, -1.0)] {
            t.push(Hit { row, score });
        }
        let rows: Vec<usize> = t.into_hits().iter().map(|h| h.row).collect();
        assert_eq!(rows, [1, 3, 4]);
        let mut none = TopK::new(0);
        none.push(Hit { row: 0, score: 1.0 });
        assert!(none.into_hits().is_empty());
    }

    #[test]
    fn recall_counts_shared_rows() {
        let h = |row| Hit { row, score: 0.0 };
        let exact = vec![vec![h(1), h(2)], vec![h(3), h(4)]];
        let approx = vec![vec![h(2), h(9)], vec![h(4), h(3)]];
        assert_eq!(recall_at(&exact, &approx, 2), 0.75);
    }
}
