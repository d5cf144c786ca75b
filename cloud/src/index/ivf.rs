//! An approximate inverted-file (IVF) index: rows are grouped into lists around spherical
//! k-means centroids, and a query scans only the lists of its best-matching centroids.

use super::{DimensionMismatch, Hit, Search, TopK, rank};
use crate::embed::vectors::dot;
use crate::embed::{Embeddings, VectorsError};

/// How an [`IvfIndex`] is built and probed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IvfParams {
    /// Number of lists (k-means centroids).
    pub lists: usize,
    /// Lists scanned per query, best centroid first.
    pub probes: usize,
    /// Lloyd iterations of spherical k-means.
    pub iterations: usize,
}

impl IvfParams {
    /// The usual choice for `rows` vectors: about √rows lists, a quarter of them probed,
    /// ten k-means iterations.
    pub fn for_rows(rows: usize) -> Self {
        let lists = (rows as f64).sqrt().ceil().max(1.0) as usize;
        Self {
            lists,
            probes: lists.div_ceil(4),
            iterations: 10,
        }
    }
}

/// Why an IVF index cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IvfError {
    #[error("an IVF index needs at least one list and one probe")]
    NoLists,
    #[error(transparent)]
    Vectors(#[from] VectorsError),
}

/// The IVF index.
#[derive(Debug, Clone)]
pub struct IvfIndex {
    vectors: Embeddings,
    centroids: Embeddings,
    /// Rows of each list, ascending.
    lists: Vec<Vec<usize>>,
    probes: usize,
}

impl IvfIndex {
    /// Clusters `vectors` into `params.lists` lists (fewer when there are fewer rows).
    /// Deterministic: centroids start at evenly spaced rows and ties go to the lower list.
    pub fn build(vectors: Embeddings, params: IvfParams) -> Result<Self, IvfError> {
        if params.lists == 0 || params.probes == 0 {
            return Err(IvfError::NoLists);
        }
        let n = vectors.len();
        let dim = vectors.dim();
        let k = params.lists.min(n.max(1));
        let start: Vec<f32> = (0..k)
            .flat_map(|c| {
                let row = (n > 0).then(|| c * n / k);
                row.map_or_else(|| vec![0.0; dim], |r| vectors.row(r).to_vec())
            })
            .collect();
        let mut centroids = Embeddings::normalize(dim, start)?;
        let mut assignment = vec![0usize; n];
        for _ in 0..=params.iterations {
            for (row, a) in vectors.rows().zip(assignment.iter_mut()) {
                *a = nearest(&centroids, row);
            }
            let mut sums = centroids.as_slice().to_vec();
            let mut counts = vec![0usize; k];
            for (row, &a) in vectors.rows().zip(&assignment) {
                let sum = &mut sums[a * dim..(a + 1) * dim];
                if counts[a] == 0 {
                    sum.fill(0.0);
                }
                counts[a] += 1;
                sum.iter_mut().zip(row).for_each(|(s, x)| *s += x);
            }
            // Spherical k-means: a centroid is its list's renormalised mean; an empty list
            // keeps its centroid.
            centroids = Embeddings::normalize(dim, sums)?;
        }
        let mut lists = vec![Vec::new(); k];
        for (row, &a) in assignment.iter().enumerate() {
            lists[a].push(row);
        }
        Ok(Self {
            vectors,
            centroids,
            lists,
            probes: params.probes.min(k),
        })
    }

    /// The number of lists.
    pub fn list_count(&self) -> usize {
        self.lists.len()
    }
}

/// The centroid most similar to `row` (the lower index on ties).
fn nearest(centroids: &Embeddings, row: &[f32]) -> usize {
    let mut best = (0, f32::NEG_INFINITY);
    for (c, centre) in centroids.rows().enumerate() {
        let s = dot(row, centre);
        if s > best.1 {
            best = (c, s);
        }
    }
    best.0
}

impl Search for IvfIndex {
    fn vectors(&self) -> &Embeddings {
        &self.vectors
    }

    fn search(&self, queries: &Embeddings, k: usize) -> Result<Vec<Vec<Hit>>, DimensionMismatch> {
        DimensionMismatch::check(queries, &self.vectors)?;
        Ok(queries
            .rows()
            .map(|q| {
                let mut centres: Vec<Hit> = self
                    .centroids
                    .rows()
                    .enumerate()
                    .map(|(row, c)| Hit {
                        row,
                        score: dot(q, c),
                    })
                    .collect();
                centres.sort_by(rank);
                let mut top = TopK::new(k);
                for c in centres.iter().take(self.probes) {
                    for &row in &self.lists[c.row] {
                        top.push(Hit {
                            row,
                            score: dot(q, self.vectors.row(row)),
                        });
                    }
                }
                top.into_hits()
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::index::tests::clustered;
    use crate::index::{ExactIndex, recall_at};

    #[test]
    fn recall_at_10_against_exact_search() {
        let v = clustered(4000, 32, 40, 11);
        let queries = clustered(200, 32, 40, 12);
        let exact = ExactIndex::new(v.clone())
            .search(&queries, 10)
            .expect("same dimension");
        let ivf = IvfIndex::build(v, IvfParams::for_rows(4000)).expect("ivf");
        let approx = ivf.search(&queries, 10).expect("same dimension");
        let recall = recall_at(&exact, &approx, 10);
        println!(
            "IVF recall@10 = {recall:.3} ({} lists, {} probes) on 4000 synthetic clustered vectors",
            ivf.list_count(),
            ivf.probes
        );
        assert!(recall >= 0.9, "recall@10 = {recall}");
    }

    #[test]
    fn probing_every_list_is_exact() {
        let v = clustered(500, 16, 9, 5);
        let q = clustered(20, 16, 9, 6);
        let exact = ExactIndex::new(v.clone()).search(&q, 10).expect("dim");
        let params = IvfParams {
            lists: 12,
            probes: 12,
            iterations: 5,
        };
        let ivf = IvfIndex::build(v, params).expect("ivf");
        assert_eq!(ivf.search(&q, 10).expect("dim"), exact);
    }

    #[test]
    fn degenerate_inputs_are_handled() {
        let params = IvfParams {
            lists: 0,
            probes: 1,
            iterations: 1,
        };
        let empty = Embeddings::empty(4).expect("dim");
        assert_eq!(
            IvfIndex::build(empty.clone(), params).err(),
            Some(IvfError::NoLists)
        );
        let ivf = IvfIndex::build(empty, IvfParams::for_rows(0)).expect("empty index");
        let q = clustered(1, 4, 1, 1);
        assert_eq!(ivf.search(&q, 3).expect("dim"), vec![Vec::<Hit>::new()]);
        assert!(ivf.search(&clustered(1, 5, 1, 1), 3).is_err());
    }
}
