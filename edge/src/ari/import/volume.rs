//! Label volumes in the cohort frame, isotropic resampling, and the binary-mask steps before
//! meshing: connected components with a size filter (in mL) and Gaussian smoothing.

use nalgebra::{Matrix3, Point3, Vector3};

use crate::body::fit::CutPlane;

/// A voxel-index to cohort-frame map, metres: `p = linear · (i, j, k) + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    pub linear: Matrix3<f64>,
    pub offset: Vector3<f64>,
}

impl Affine {
    pub fn apply(&self, ijk: &Vector3<f64>) -> Point3<f64> {
        Point3::from(self.linear * ijk + self.offset)
    }

    /// The length of each voxel axis, metres.
    pub fn spacing(&self) -> Vector3<f64> {
        Vector3::from_fn(|a, _| self.linear.column(a).norm())
    }
}

/// An integer label map, `i` fastest, with its voxel-to-cohort-frame affine.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelVolume {
    dims: [usize; 3],
    labels: Vec<u16>,
    affine: Affine,
}

impl LabelVolume {
    pub fn new(dims: [usize; 3], labels: Vec<u16>, affine: Affine) -> Result<Self, String> {
        if labels.len() != dims.iter().product::<usize>() || dims.contains(&0) {
            return Err(format!("{} labels for dims {dims:?}", labels.len()));
        }
        Ok(LabelVolume {
            dims,
            labels,
            affine,
        })
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    pub fn affine(&self) -> &Affine {
        &self.affine
    }

    pub fn label(&self, i: usize, j: usize, k: usize) -> u16 {
        self.labels[i + self.dims[0] * (j + self.dims[1] * k)]
    }

    /// The labels, `i` fastest.
    pub fn labels(&self) -> &[u16] {
        &self.labels
    }

    /// The six outer faces of the voxel grid (half a voxel beyond the edge voxels' centres),
    /// each inside towards the volume, in the cohort frame: the box the volume images.
    /// `None` for a singular affine.
    pub fn faces(&self) -> Option<Vec<CutPlane>> {
        let inverse = self.affine.linear.try_inverse()?;
        let mut faces = Vec::with_capacity(6);
        for a in 0..3 {
            // The gradient of the voxel coordinate `a` in the cohort frame.
            let gradient: Vector3<f64> = inverse.row(a).transpose();
            for (at, inward) in [(-0.5, gradient), (self.dims[a] as f64 - 0.5, -gradient)] {
                let mut ijk = Vector3::zeros();
                ijk[a] = at;
                faces.push(CutPlane::new(self.affine.apply(&ijk), inward).ok()?);
            }
        }
        Some(faces)
    }

    /// The faces of [`faces`](Self::faces) (by index) on whose edge slice some voxel has a
    /// label in `ids` (sorted): the structure is cut off there.
    pub fn border_faces(&self, ids: &[u16]) -> Vec<usize> {
        let [nx, ny, nz] = self.dims;
        let on = |a: usize, n: usize| -> bool {
            let (ri, rj, rk) = match a {
                0 => (n..=n, 0..=ny - 1, 0..=nz - 1),
                1 => (0..=nx - 1, n..=n, 0..=nz - 1),
                _ => (0..=nx - 1, 0..=ny - 1, n..=n),
            };
            rk.clone().any(|k| {
                rj.clone().any(|j| {
                    ri.clone()
                        .any(|i| ids.binary_search(&self.label(i, j, k)).is_ok())
                })
            })
        };
        (0..3)
            .flat_map(|a| [(a, 0), (a, self.dims[a] - 1)])
            .enumerate()
            .filter(|&(_, (a, n))| on(a, n))
            .map(|(f, _)| f)
            .collect()
    }

    /// Voxel volume, mL.
    pub fn voxel_ml(&self) -> f64 {
        self.affine.linear.determinant().abs() * 1e6
    }

    /// Nearest-neighbour resampling along the voxel axes to cubic voxels of side `spacing_m`
    /// over the same extent (the orientation, origin and labels are kept).
    pub fn resample_isotropic(&self, spacing_m: f64) -> LabelVolume {
        let old = self.affine.spacing();
        let step: [f64; 3] = std::array::from_fn(|a| spacing_m / old[a]);
        let dims: [usize; 3] =
            std::array::from_fn(|a| ((self.dims[a] - 1) as f64 / step[a]).floor() as usize + 1);
        let index: [Vec<usize>; 3] = std::array::from_fn(|a| {
            (0..dims[a])
                .map(|n| ((n as f64 * step[a]).round() as usize).min(self.dims[a] - 1))
                .collect()
        });
        let mut labels = Vec::with_capacity(dims.iter().product());
        for &k in &index[2] {
            for &j in &index[1] {
                for &i in &index[0] {
                    labels.push(self.label(i, j, k));
                }
            }
        }
        let linear = Matrix3::from_columns(&std::array::from_fn::<_, 3, _>(|a| {
            self.affine.linear.column(a) * step[a]
        }));
        LabelVolume {
            dims,
            labels,
            affine: Affine {
                linear,
                offset: self.affine.offset,
            },
        }
    }

    /// The voxels whose label is in `ids` (a sorted list), as a padded [`Mask`]; `None`
    /// when there is none.
    pub fn mask(&self, ids: &[u16], pad: usize) -> Option<Mask> {
        let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
        let mut any = false;
        self.for_each_voxel(|ijk, l| {
            if ids.binary_search(&l).is_ok() {
                any = true;
                for a in 0..3 {
                    lo[a] = lo[a].min(ijk[a]);
                    hi[a] = hi[a].max(ijk[a]);
                }
            }
        });
        if !any {
            return None;
        }
        let dims: [usize; 3] = std::array::from_fn(|a| hi[a] - lo[a] + 1 + 2 * pad);
        let mut mask = Mask {
            dims,
            values: vec![0.0; dims.iter().product()],
            origin: std::array::from_fn(|a| lo[a] as f64 - pad as f64),
        };
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    if ids.binary_search(&self.label(i, j, k)).is_ok() {
                        let at = mask.index(i - lo[0] + pad, j - lo[1] + pad, k - lo[2] + pad);
                        mask.values[at] = 1.0;
                    }
                }
            }
        }
        Some(mask)
    }

    /// Calls `f` with every voxel index and label, `i` fastest.
    pub fn for_each_voxel(&self, mut f: impl FnMut([usize; 3], u16)) {
        let [nx, ny, _] = self.dims;
        for (n, &l) in self.labels.iter().enumerate() {
            f([n % nx, (n / nx) % ny, n / (nx * ny)], l);
        }
    }

    /// Cohort-frame centres of the voxels whose label is in `ids` (sorted).
    pub fn voxel_centres(&self, ids: &[u16]) -> Vec<Point3<f64>> {
        let mut out = Vec::new();
        self.for_each_voxel(|ijk, l| {
            if ids.binary_search(&l).is_ok() {
                out.push(self.affine.apply(&Vector3::from(ijk.map(|c| c as f64))));
            }
        });
        out
    }
}

/// A scalar field on a box of voxels of a [`LabelVolume`] (`i` fastest); `origin` is the
/// box's first voxel in the volume's (fractional) voxel indices.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    pub dims: [usize; 3],
    pub values: Vec<f32>,
    pub origin: [f64; 3],
}

impl Mask {
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Keeps the 6-connected components of voxels `> 0.5` with at least `min_voxels` voxels
    /// (all of them when `largest_only` is false, else only the largest); returns the kept
    /// voxel count. Components are labelled in scan order, so the result is deterministic.
    pub fn filter_components(&mut self, min_voxels: usize, largest_only: bool) -> usize {
        let (component, sizes) = components(self.dims, |v| self.values[v] > 0.5);
        let largest = largest_component(&sizes);
        let keep: Vec<bool> = sizes
            .iter()
            .enumerate()
            .map(|(i, &s)| s >= min_voxels && (!largest_only || Some(i as u32) == largest))
            .collect();
        let mut kept = 0;
        for (v, c) in self.values.iter_mut().zip(&component) {
            if *c != u32::MAX && keep[*c as usize] {
                kept += 1;
            } else {
                *v = 0.0;
            }
        }
        kept
    }

    /// Separable Gaussian smoothing with standard deviation `sigma` voxels (kernel truncated at
    /// `3σ` and normalised; zero outside the box).
    pub fn smooth(&mut self, sigma: f64) {
        let radius = (3.0 * sigma).ceil() as isize;
        let kernel: Vec<f32> = {
            let raw: Vec<f64> = (-radius..=radius)
                .map(|x| (-(x * x) as f64 / (2.0 * sigma * sigma)).exp())
                .collect();
            let total: f64 = raw.iter().sum();
            raw.iter().map(|w| (w / total) as f32).collect()
        };
        let strides = [1, self.dims[0], self.dims[0] * self.dims[1]];
        let mut scratch = vec![0.0f32; self.values.len()];
        for (&dim, &stride) in self.dims.iter().zip(&strides) {
            let len = dim as isize;
            for (v, out) in scratch.iter_mut().enumerate() {
                let pos = ((v / stride) % dim) as isize;
                let mut acc = 0.0f32;
                for (t, w) in kernel.iter().enumerate() {
                    let q = pos + t as isize - radius;
                    if (0..len).contains(&q) {
                        acc += w * self.values[(v as isize + (q - pos) * stride as isize) as usize];
                    }
                }
                *out = acc;
            }
            std::mem::swap(&mut self.values, &mut scratch);
        }
    }
}

/// The 6-connected components of the voxels of a `dims` grid (`i` fastest) for which
/// `occupied` holds, labelled in scan order: each voxel's component (`u32::MAX` for an
/// unoccupied one) and each component's voxel count.
pub(crate) fn components(
    dims: [usize; 3],
    occupied: impl Fn(usize) -> bool,
) -> (Vec<u32>, Vec<usize>) {
    let n = dims.iter().product();
    let mut component = vec![u32::MAX; n];
    let mut sizes: Vec<usize> = Vec::new();
    let mut stack = Vec::new();
    for seed in 0..n {
        if !occupied(seed) || component[seed] != u32::MAX {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        component[seed] = id;
        stack.push(seed);
        while let Some(v) = stack.pop() {
            size += 1;
            for w in face_neighbours(v, dims).into_iter().flatten() {
                if occupied(w) && component[w] == u32::MAX {
                    component[w] = id;
                    stack.push(w);
                }
            }
        }
        sizes.push(size);
    }
    (component, sizes)
}

/// The largest of the components of [`components`] (the first in scan order among equals).
pub(crate) fn largest_component(sizes: &[usize]) -> Option<u32> {
    sizes
        .iter()
        .enumerate()
        .max_by_key(|(i, s)| (**s, std::cmp::Reverse(*i)))
        .map(|(i, _)| i as u32)
}

/// The up to six face neighbours of voxel `v` (index `i + nx (j + ny k)`) in a grid of
/// `dims` voxels: `None` past a border.
pub(crate) fn face_neighbours(v: usize, dims: [usize; 3]) -> [Option<usize>; 6] {
    let [nx, ny, nz] = dims;
    let (i, j, k) = (v % nx, (v / nx) % ny, v / (nx * ny));
    [
        (i > 0).then(|| v - 1),
        (i + 1 < nx).then(|| v + 1),
        (j > 0).then(|| v - nx),
        (j + 1 < ny).then(|| v + nx),
        (k > 0).then(|| v - nx * ny),
        (k + 1 < nz).then(|| v + nx * ny),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume(
        dims: [usize; 3],
        spacing: [f64; 3],
        f: impl Fn(usize, usize, usize) -> u16,
    ) -> LabelVolume {
        let mut labels = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    labels.push(f(i, j, k));
                }
            }
        }
        let affine = Affine {
            linear: Matrix3::from_diagonal(&Vector3::from(spacing)),
            offset: Vector3::zeros(),
        };
        LabelVolume::new(dims, labels, affine).unwrap()
    }

    #[test]
    fn resampling_makes_cubic_voxels_over_the_same_extent() {
        let v = volume([4, 4, 3], [0.002, 0.002, 0.008], |_, _, k| k as u16);
        let iso = v.resample_isotropic(0.002);
        assert_eq!(iso.dims(), [4, 4, 9]);
        assert!((iso.affine().spacing() - Vector3::repeat(0.002)).norm() < 1e-15);
        // Slice 4 (8 mm) is the old slice 1; slice 6 (12 mm) rounds to old slice 2 (16 mm).
        assert_eq!(iso.label(0, 0, 4), 1);
        assert_eq!(iso.label(0, 0, 6), 2);
        assert!((iso.voxel_ml() - 0.008).abs() < 1e-12);
    }

    #[test]
    fn small_components_are_dropped() {
        // A 3x3x3 block and a single stray voxel.
        let v = volume([10, 5, 5], [0.001; 3], |i, j, k| {
            u16::from((i < 3 && j < 3 && k < 3) || (i == 8 && j == 2 && k == 2))
        });
        let mut m = v.mask(&[1], 1).unwrap();
        assert_eq!(m.filter_components(2, false), 27);
        let mut m = v.mask(&[1], 1).unwrap();
        assert_eq!(m.filter_components(1, false), 28);
        assert_eq!(m.filter_components(1, true), 27);
    }

    #[test]
    fn smoothing_preserves_mass() {
        let v = volume([9, 9, 9], [0.001; 3], |i, j, k| {
            u16::from(i == 4 && j == 4 && k == 4)
        });
        let mut m = v.mask(&[1], 4).unwrap();
        m.smooth(1.0);
        let total: f32 = m.values.iter().sum();
        assert!((total - 1.0).abs() < 1e-5);
        let centre = m.index(4, 4, 4);
        assert!(m.values[centre] > m.values[centre + 1]);
    }
}
