//! A row-major matrix of L2-normalised `f32` vectors.

/// Why a set of vectors was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VectorsError {
    #[error("vector dimension must be positive")]
    ZeroDimension,
    #[error("{len} values do not fill rows of dimension {dim}")]
    Ragged { len: usize, dim: usize },
    #[error("row {row} has a non-finite value")]
    NonFinite { row: usize },
    #[error("row {row} is neither unit-norm nor zero")]
    NotUnit { row: usize },
}

/// `rows × dim` values, row-major; every row has unit L2 norm, or is all zeros when its input
/// had no direction (an all-zero row scores 0 against everything).
#[derive(Debug, Clone, PartialEq)]
pub struct Embeddings {
    dim: usize,
    data: Vec<f32>,
}

impl Embeddings {
    /// Normalises each row of `data` (row-major, `dim` columns) to unit L2 norm.
    pub fn normalize(dim: usize, mut data: Vec<f32>) -> Result<Self, VectorsError> {
        if dim == 0 {
            return Err(VectorsError::ZeroDimension);
        }
        if data.len() % dim != 0 {
            return Err(VectorsError::Ragged {
                len: data.len(),
                dim,
            });
        }
        for (row, v) in data.chunks_exact_mut(dim).enumerate() {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(VectorsError::NonFinite { row });
            }
            let norm = dot(v, v).sqrt();
            if norm > 0.0 {
                v.iter_mut().for_each(|x| *x /= norm);
            }
        }
        Ok(Self { dim, data })
    }

    /// Rows that are already unit-norm (or zero), kept bit for bit: for reading back a
    /// matrix written earlier. A row whose norm is off by more than 1e-4 is rejected.
    pub fn from_normalized(dim: usize, data: Vec<f32>) -> Result<Self, VectorsError> {
        let checked = Self::normalize(dim, Vec::new()).map(|e| e.dim)?;
        if data.len() % checked != 0 {
            return Err(VectorsError::Ragged {
                len: data.len(),
                dim,
            });
        }
        for (row, v) in data.chunks_exact(dim).enumerate() {
            let norm = dot(v, v);
            if !norm.is_finite() || (norm != 0.0 && (norm.sqrt() - 1.0).abs() > 1e-4) {
                return Err(VectorsError::NotUnit { row });
            }
        }
        Ok(Self { dim, data })
    }

    /// An empty matrix of dimension `dim`.
    pub fn empty(dim: usize) -> Result<Self, VectorsError> {
        Self::normalize(dim, Vec::new())
    }

    /// The vector dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// All rows, in order.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[f32]> {
        self.data.chunks_exact(self.dim)
    }

    /// The values, row-major.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// Appends the rows of `other`, which must have the same dimension.
    pub fn extend(&mut self, other: &Embeddings) -> Result<(), VectorsError> {
        if other.dim != self.dim {
            return Err(VectorsError::Ragged {
                len: other.data.len(),
                dim: self.dim,
            });
        }
        self.data.extend_from_slice(&other.data);
        Ok(())
    }
}

/// Independent partial sums of [`dot`]: enough for the compiler to keep several SIMD
/// registers busy (four SSE or two AVX vectors of `f32`), on any x86-64 or aarch64 target.
const LANES: usize = 16;

/// The dot product of two equally long slices, summed in a fixed order (sixteen interleaved
/// partial sums, added pairwise, then the tail in order), so the same inputs give the same
/// bits on every machine: the order is fixed by this code, not by the CPU's vector width,
/// and Rust never fuses `a * b + c` into an FMA on its own.
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0.0f32; LANES];
    let mut ca = a.chunks_exact(LANES);
    let mut cb = b.chunks_exact(LANES);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for ((s, a), b) in acc.iter_mut().zip(x).zip(y) {
            *s += a * b;
        }
    }
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for i in 0..width {
            acc[i] += acc[i + width];
        }
    }
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    acc[0] + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_unit_norm_and_zero_rows_stay_zero() {
        let e = Embeddings::normalize(3, vec![3.0, 0.0, 4.0, 0.0, 0.0, 0.0]).expect("valid");
        assert_eq!(e.len(), 2);
        assert_eq!(e.row(0), [0.6, 0.0, 0.8]);
        assert_eq!(e.row(1), [0.0, 0.0, 0.0]);
        assert!((dot(e.row(0), e.row(0)) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn bad_shapes_are_rejected() {
        assert_eq!(
            Embeddings::normalize(0, vec![]),
            Err(VectorsError::ZeroDimension)
        );
        assert_eq!(
            Embeddings::normalize(2, vec![1.0; 3]),
            Err(VectorsError::Ragged { len: 3, dim: 2 })
        );
        assert_eq!(
            Embeddings::normalize(1, vec![1.0, f32::NAN]),
            Err(VectorsError::NonFinite { row: 1 })
        );
    }

    #[test]
    fn normalised_rows_are_kept_bit_for_bit() {
        let e = Embeddings::normalize(3, vec![1.0, 2.0, 3.0]).expect("valid");
        let back = Embeddings::from_normalized(3, e.as_slice().to_vec()).expect("unit rows");
        assert_eq!(back, e);
        assert_eq!(
            Embeddings::from_normalized(2, vec![1.0, 1.0]),
            Err(VectorsError::NotUnit { row: 0 })
        );
    }

    #[test]
    fn dot_handles_tails() {
        let a: Vec<f32> = (0..7).map(|i| i as f32).collect();
        assert_eq!(dot(&a, &a), (0..7).map(|i| (i * i) as f32).sum::<f32>());
    }
}
