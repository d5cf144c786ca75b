//! The body of a CT scan whose segmentation labels organs only (TotalSegmentator): the mask
//! that its skin is meshed from.
//!
//! 1. Voxels above [`BODY_HU`] (air and lung are below it; fat, soft tissue and bone above);
//!    read by [`nifti::read_ct_above`](super::nifti::read_ct_above).
//! 2. Holes filled slice by slice across the voxel axis nearest superior–inferior: whatever
//!    the slice's outside air does not reach (bowel gas, the lung bases) is body.
//! 3. An opening against the patient table: erosion by [`TABLE_OPENING_VOXELS`] (a cube),
//!    the largest 6-connected component kept, dilation by the same cube within the filled
//!    mask. A table plate thinner than `2 r + 1` voxels does not survive the erosion; the
//!    body does.

use super::volume::{LabelVolume, components, largest_component};

/// The body threshold, Hounsfield units.
pub const BODY_HU: f64 = -500.0;
/// The half-width of the opening's cube, voxels.
pub const TABLE_OPENING_VOXELS: usize = 2;

/// The body mask (label 1) of a thresholded CT (label 1 above [`BODY_HU`]).
pub fn body_mask(above: &LabelVolume) -> LabelVolume {
    let dims = above.dims();
    let mut mask: Vec<bool> = above.labels().iter().map(|&l| l > 0).collect();
    fill_slices(&mut mask, dims, slice_axis(above));
    let mut core = mask.clone();
    for a in 0..3 {
        sweep(&mut core, dims, a, TABLE_OPENING_VOXELS, false);
    }
    keep_largest(&mut core, dims);
    for a in 0..3 {
        sweep(&mut core, dims, a, TABLE_OPENING_VOXELS, true);
    }
    let labels = core
        .iter()
        .zip(&mask)
        .map(|(&c, &m)| u16::from(c && m))
        .collect();
    // Same dims and affine as `above`, so this cannot fail.
    LabelVolume::new(dims, labels, *above.affine()).unwrap_or_else(|_| above.clone())
}

/// The voxel axis whose direction is nearest the cohort frame's superior axis (+y).
fn slice_axis(volume: &LabelVolume) -> usize {
    let linear = volume.affine().linear;
    (0..3)
        .max_by(|&a, &b| {
            let share = |c: usize| linear[(1, c)].abs() / linear.column(c).norm();
            share(a).total_cmp(&share(b))
        })
        .unwrap_or(2)
}

fn index(dims: [usize; 3], v: [usize; 3]) -> usize {
    v[0] + dims[0] * (v[1] + dims[1] * v[2])
}

/// Fills, in every slice across `axis`, the voxels that the slice's border air does not
/// reach through 4-connected air.
fn fill_slices(mask: &mut [bool], dims: [usize; 3], axis: usize) {
    let (u, w) = match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let (nu, nw) = (dims[u], dims[w]);
    let mut outside = vec![false; nu * nw];
    let mut stack = Vec::new();
    for s in 0..dims[axis] {
        let at = |a: usize, b: usize| {
            let mut v = [0; 3];
            v[axis] = s;
            v[u] = a;
            v[w] = b;
            index(dims, v)
        };
        outside.fill(false);
        for a in 0..nu {
            for b in 0..nw {
                let border = a == 0 || b == 0 || a + 1 == nu || b + 1 == nw;
                if border && !mask[at(a, b)] {
                    outside[a + nu * b] = true;
                    stack.push((a, b));
                }
            }
        }
        while let Some((a, b)) = stack.pop() {
            let next = [
                (a > 0).then(|| (a - 1, b)),
                (a + 1 < nu).then(|| (a + 1, b)),
                (b > 0).then(|| (a, b - 1)),
                (b + 1 < nw).then(|| (a, b + 1)),
            ];
            for (c, d) in next.into_iter().flatten() {
                if !outside[c + nu * d] && !mask[at(c, d)] {
                    outside[c + nu * d] = true;
                    stack.push((c, d));
                }
            }
        }
        for a in 0..nu {
            for b in 0..nw {
                if !outside[a + nu * b] {
                    mask[at(a, b)] = true;
                }
            }
        }
    }
}

/// One-dimensional erosion (`dilate` false: every voxel within `r` along `axis` set) or
/// dilation (any voxel within `r` set); past the border counts as unset.
fn sweep(mask: &mut [bool], dims: [usize; 3], axis: usize, r: usize, dilate: bool) {
    let stride = [1, dims[0], dims[0] * dims[1]][axis];
    let n = dims[axis];
    let source = mask.to_vec();
    for (v, out) in mask.iter_mut().enumerate() {
        let pos = (v / stride) % n;
        let lo = pos.saturating_sub(r);
        let hi = (pos + r).min(n - 1);
        let mut window = (lo..=hi).map(|q| source[v - pos * stride + q * stride]);
        *out = if dilate {
            window.any(|x| x)
        } else {
            pos >= r && pos + r < n && window.all(|x| x)
        };
    }
}

/// Keeps the largest 6-connected component (the first in scan order among equals).
fn keep_largest(mask: &mut [bool], dims: [usize; 3]) {
    let (component, sizes) = components(dims, |v| mask[v]);
    let largest = largest_component(&sizes);
    for (m, c) in mask.iter_mut().zip(&component) {
        *m = *m && Some(*c) == largest;
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Vector3};

    use super::*;
    use crate::ari::import::volume::Affine;

    /// Synthetic: a 20 x 20 x 10 voxel "body" block with an internal gas pocket, resting
    /// through a narrow bridge on a 2-voxel-thick "table" plate that is wider than it.
    #[test]
    fn the_body_keeps_its_cavities_and_loses_the_table() {
        let dims = [40, 40, 12];
        let mut labels = vec![0u16; dims.iter().product()];
        for k in 1..11 {
            for j in 0..40 {
                for i in 0..40 {
                    let body = (10..30).contains(&i) && (8..28).contains(&j);
                    let gas = (18..22).contains(&i) && (16..20).contains(&j);
                    let table = (4..6).contains(&j);
                    // Where the body rests on the table: a bridge across the gap.
                    let bridge = (6..8).contains(&j) && (19..21).contains(&i);
                    if (body && !gas) || table || bridge {
                        labels[i + 40 * (j + 40 * k)] = 1;
                    }
                }
            }
        }
        // Voxel axes i → x (left), j → z (anterior), k → y (superior), 3 mm.
        let linear = Matrix3::from_columns(&[Vector3::x(), Vector3::z(), Vector3::y()]) * 0.003;
        let affine = Affine {
            linear,
            offset: Vector3::zeros(),
        };
        let above = LabelVolume::new(dims, labels, affine).unwrap();
        let body = body_mask(&above);
        let at = |i: usize, j: usize, k: usize| body.label(i, j, k);
        assert_eq!(at(20, 18, 5), 1, "the gas pocket is filled");
        assert_eq!(at(20, 12, 5), 1, "the body stays");
        assert_eq!(at(2, 5, 5), 0, "the table is gone");
        assert_eq!(at(15, 4, 5), 0, "also under the body");
        assert_eq!(at(20, 5, 5), 0, "and under the bridge");
        assert_eq!(at(20, 30, 5), 0, "air stays air");
    }
}
