//! Exact inner-product search as a blocked matrix product.

use super::{DimensionMismatch, Hit, Search, TopK};
use crate::embed::Embeddings;
use crate::embed::vectors::dot;

/// Database rows scored per block: a block of 256 × 384 `f32` (384 KiB) stays in cache
/// while every query of the batch passes over it.
const BLOCK_ROWS: usize = 256;

/// Exact search: every query is scored against every row. Each score is one [`dot`] in a
/// fixed summation order, so results do not depend on blocking or batch size.
#[derive(Debug, Clone)]
pub struct ExactIndex {
    vectors: Embeddings,
}

impl ExactIndex {
    /// An index over `vectors`.
    pub fn new(vectors: Embeddings) -> Self {
        Self { vectors }
    }
}

impl Search for ExactIndex {
    fn vectors(&self) -> &Embeddings {
        &self.vectors
    }

    fn search(&self, queries: &Embeddings, k: usize) -> Result<Vec<Vec<Hit>>, DimensionMismatch> {
        DimensionMismatch::check(queries, &self.vectors)?;
        let mut tops: Vec<TopK> = (0..queries.len()).map(|_| TopK::new(k)).collect();
        let dim = self.vectors.dim();
        for (b, block) in self.vectors.as_slice().chunks(BLOCK_ROWS * dim).enumerate() {
            for (q, top) in queries.rows().zip(tops.iter_mut()) {
                for (i, row) in block.chunks_exact(dim).enumerate() {
                    top.push(Hit {
                        row: b * BLOCK_ROWS + i,
                        score: dot(q, row),
                    });
                }
            }
        }
        Ok(tops.into_iter().map(TopK::into_hits).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::tests::clustered;

    #[test]
    fn finds_each_row_as_its_own_nearest_neighbour() {
        let v = clustered(600, 16, 7, 1);
        let index = ExactIndex::new(v.clone());
        let hits = index.search(&v, 5).expect("same dimension");
        for (i, h) in hits.iter().enumerate() {
            assert_eq!(h.len(), 5);
            assert_eq!(h[0].row, i);
            assert!((h[0].score - 1.0).abs() < 1e-5);
            assert!(h.windows(2).all(|w| w[0].score >= w[1].score));
        }
    }

    #[test]
    fn matches_a_brute_force_sort() {
        let v = clustered(300, 8, 5, 2);
        let q = clustered(4, 8, 3, 9);
        let index = ExactIndex::new(v.clone());
        for (qi, hits) in index.search(&q, 10).expect("dim").iter().enumerate() {
            let mut all: Vec<Hit> = v
                .rows()
                .enumerate()
                .map(|(row, r)| Hit {
                    row,
                    score: dot(q.row(qi), r),
                })
                .collect();
            all.sort_by(crate::index::rank);
            assert_eq!(hits.as_slice(), &all[..10]);
        }
    }

    #[test]
    fn a_query_of_another_dimension_finds_nothing() {
        let index = ExactIndex::new(clustered(10, 8, 2, 3));
        let err = index.search(&clustered(1, 4, 1, 4), 3);
        assert_eq!(err, Err(DimensionMismatch { query: 4, index: 8 }));
    }
}
