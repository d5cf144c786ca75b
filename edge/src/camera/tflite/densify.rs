//! DENSIFY: a sparse constant (TFLite's TACO format, [`Sparsity`]) to its dense bytes, as
//! TFLite's `FormatConverter` does it. Every size and index is checked against the dense
//! shape, so a corrupt sparse tensor is an error and the work is bounded by the shape.

use super::TfliteError;
use super::graph::{SparseDim, Sparsity};

/// The dense little-endian bytes of `values` (elements `elem` bytes wide) laid out by
/// `sparsity` into `shape`.
pub fn densify(
    name: &str,
    shape: &[usize],
    elem: usize,
    sparsity: &Sparsity,
    values: &[u8],
) -> Result<Vec<u8>, TfliteError> {
    let bad = |why: String| TfliteError::Invalid(format!("sparse tensor `{name}`: {why}"));
    let rank = shape.len();
    let levels = sparsity.traversal_order.len();
    let blocks = sparsity.block_map.len();
    if levels != rank + blocks || sparsity.dims.len() != levels {
        return Err(bad(format!(
            "{levels} traversal levels and {} dimension records for rank {rank} with {blocks} blocks",
            sparsity.dims.len()
        )));
    }
    // Block sizes: the dense sizes of the block levels, in block order.
    let mut block_size = vec![0usize; blocks];
    for (l, &t) in sparsity.traversal_order.iter().enumerate() {
        if t >= levels || (l < rank) != (t < rank) {
            return Err(bad(format!("traversal level {l} names dimension {t}")));
        }
        if t >= rank {
            match &sparsity.dims[l] {
                SparseDim::Dense { size } if *size > 0 => block_size[t - rank] = *size,
                _ => return Err(bad("a block dimension must be dense".into())),
            }
        }
    }
    // The size each level must have.
    let mut expected = vec![0usize; levels];
    for (l, &t) in sparsity.traversal_order.iter().enumerate() {
        expected[l] = if t < rank {
            let mut size = shape[t];
            for (b, &d) in sparsity.block_map.iter().enumerate() {
                if d >= rank {
                    return Err(bad(format!("block map names dimension {d}")));
                }
                if d == t {
                    if size % block_size[b] != 0 {
                        return Err(bad(format!("dimension {t} not divisible by its block")));
                    }
                    size /= block_size[b];
                }
            }
            size
        } else {
            block_size[t - rank]
        };
        if let SparseDim::Dense { size } = &sparsity.dims[l] {
            if *size != expected[l] {
                return Err(bad(format!(
                    "level {l} has dense size {size}, expected {}",
                    expected[l]
                )));
            }
        }
    }
    let total: usize = shape.iter().product();
    let mut dense = vec![0u8; total * elem];
    let mut walk = Walk {
        sparsity,
        shape,
        block_size: &block_size,
        expected: &expected,
        elem,
        values,
        next_value: 0,
        dense: &mut dense,
        coords: vec![0; levels],
    };
    walk.level(0, 0).map_err(bad)?;
    Ok(dense)
}

struct Walk<'a> {
    sparsity: &'a Sparsity,
    shape: &'a [usize],
    block_size: &'a [usize],
    expected: &'a [usize],
    elem: usize,
    values: &'a [u8],
    next_value: usize,
    dense: &'a mut [u8],
    coords: Vec<usize>,
}

impl Walk<'_> {
    fn level(&mut self, level: usize, parent: usize) -> Result<(), String> {
        if level == self.coords.len() {
            return self.store();
        }
        match &self.sparsity.dims[level] {
            SparseDim::Dense { size } => {
                for i in 0..*size {
                    self.coords[level] = i;
                    self.level(level + 1, parent * size + i)?;
                }
            }
            SparseDim::Csr { segments, indices } => {
                let (Some(&lo), Some(&hi)) = (segments.get(parent), segments.get(parent + 1))
                else {
                    return Err(format!("level {level}: segment {parent} missing"));
                };
                if lo > hi || hi > indices.len() {
                    return Err(format!("level {level}: segment {lo}..{hi} out of range"));
                }
                for (p, &index) in indices.iter().enumerate().take(hi).skip(lo) {
                    if index >= self.expected[level] {
                        return Err(format!("level {level}: index {index} out of range"));
                    }
                    self.coords[level] = index;
                    self.level(level + 1, p)?;
                }
            }
        }
        Ok(())
    }

    fn store(&mut self) -> Result<(), String> {
        let rank = self.shape.len();
        let mut orig = vec![0usize; rank];
        for (l, &t) in self.sparsity.traversal_order.iter().enumerate() {
            if l < rank {
                orig[t] = self.coords[l];
            }
        }
        for (l, &t) in self.sparsity.traversal_order.iter().enumerate().skip(rank) {
            let b = t - rank;
            let d = self.sparsity.block_map[b];
            orig[d] = orig[d] * self.block_size[b] + self.coords[l];
        }
        let flat = orig
            .iter()
            .zip(self.shape)
            .fold(0usize, |acc, (i, n)| acc * n + i);
        let src = self.next_value * self.elem;
        let value = self.values.get(src..src + self.elem).ok_or_else(|| {
            format!(
                "more stored positions than the {} values",
                self.values.len() / self.elem.max(1)
            )
        })?;
        self.dense[flat * self.elem..(flat + 1) * self.elem].copy_from_slice(value);
        self.next_value += 1;
        Ok(())
    }
}
