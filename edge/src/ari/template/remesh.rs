//! A closed, manifold remesh of an arbitrary triangle surface (open patches, overlapping
//! parts, internal structures): the surface is rasterised into a voxel shell, gaps are
//! closed morphologically, the outside is flood-filled, and the solid's boundary is
//! extracted with the import's smoothing and marching cubes, then simplified to a face
//! budget by [`decimate`](super::decimate::decimate).
//!
//! Steps, with `h` the voxel side (metres):
//! 1. shell: every voxel that contains a point of a triangle sampled every `h/2`;
//! 2. closing: the shell is dilated by [`CLOSING_VOXELS`] (6-neighbourhood), the outside
//!    flood-filled from the padded box's corner, the complement (the solid) eroded back by
//!    the same amount, so gaps narrower than about `2 · CLOSING_VOXELS · h` are bridged;
//! 3. the largest 6-connected component, Gaussian smoothing σ = 1 voxel, the isosurface at
//!    0.5 ([`marching_cubes::extract`]).

use nalgebra::{Point3, Vector3};

use super::Template;
use super::decimate::decimate;
use crate::ari::import::marching_cubes;
use crate::ari::import::volume::{Mask, face_neighbours};

/// Dilation (and erosion) radius of the closing, voxels.
pub const CLOSING_VOXELS: usize = 3;
/// Smoothing before the isosurface, voxels.
pub const SMOOTHING_VOXELS: f64 = 1.0;

fn morph(solid: &mut [bool], dims: [usize; 3], dilate: bool) {
    let src = solid.to_vec();
    for v in 0..src.len() {
        if src[v] != dilate
            && face_neighbours(v, dims)
                .into_iter()
                .flatten()
                .any(|w| src[w] == dilate)
        {
            solid[v] = dilate;
        }
    }
}

/// The remeshed surface of `vertices`/`triangles` (metres) on voxels of side `voxel_m`,
/// simplified to at most `target_faces` faces; vertices in the input's frame. `None` when
/// nothing solid remains.
pub fn remesh(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    voxel_m: f64,
    target_faces: usize,
) -> Option<Template> {
    let (lo, hi) = vertices.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    if !(lo.x.is_finite() && hi.x.is_finite()) || voxel_m <= 0.0 {
        return None;
    }
    let pad = (CLOSING_VOXELS + (3.0 * SMOOTHING_VOXELS).ceil() as usize + 2) as f64;
    let origin = lo - Vector3::repeat(pad * voxel_m);
    let dims: [usize; 3] =
        std::array::from_fn(|a| ((hi[a] - lo[a]) / voxel_m + 2.0 * pad).ceil() as usize + 1);
    let [nx, ny, nz] = dims;
    let index = |p: &Point3<f64>| -> usize {
        let q = (p - origin) / voxel_m;
        let c: [usize; 3] =
            std::array::from_fn(|a| (q[a].floor().max(0.0) as usize).min(dims[a] - 1));
        c[0] + nx * (c[1] + ny * c[2])
    };
    let mut shell = vec![false; nx * ny * nz];
    for t in triangles {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        let steps = ((2.0 * longest / voxel_m).ceil() as usize).max(1);
        for i in 0..=steps {
            for j in 0..=(steps - i) {
                let (u, v) = (i as f64 / steps as f64, j as f64 / steps as f64);
                shell[index(&(a + (b - a) * u + (c - a) * v))] = true;
            }
        }
    }
    for _ in 0..CLOSING_VOXELS {
        morph(&mut shell, dims, true);
    }
    // Flood the outside from the corner (always outside: the box is padded).
    let mut outside = vec![false; shell.len()];
    let mut stack = vec![0usize];
    outside[0] = true;
    while let Some(v) = stack.pop() {
        let n = face_neighbours(v, [nx, ny, nz]);
        for w in n.into_iter().flatten() {
            if !outside[w] && !shell[w] {
                outside[w] = true;
                stack.push(w);
            }
        }
    }
    let mut solid: Vec<bool> = outside.iter().map(|o| !o).collect();
    for _ in 0..CLOSING_VOXELS {
        morph(&mut solid, dims, false);
    }
    let mut mask = Mask {
        dims,
        values: solid.iter().map(|&s| f32::from(u8::from(s))).collect(),
        origin: [0.0; 3],
    };
    if mask.filter_components(1, true) == 0 {
        return None;
    }
    mask.smooth(SMOOTHING_VOXELS);
    let iso = marching_cubes::extract(&mask, 0.5);
    // Voxel `i` covers `[origin + i h, origin + (i + 1) h)`: its value sits at its centre.
    let world: Vec<Point3<f64>> = iso
        .vertices
        .iter()
        .map(|p| origin + (p.coords + Vector3::repeat(0.5)) * voxel_m)
        .collect();
    let (vertices, triangles) = decimate(&world, &iso.triangles, target_faces);
    (!triangles.is_empty()).then_some(Template {
        vertices,
        triangles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::decompose::{axis_std, centroid};
    use crate::ari::template::icosphere;

    #[test]
    fn an_open_sphere_remeshes_to_a_closed_sphere() {
        // A sphere of radius 3 cm with a band of faces removed (a gap of ~3 mm).
        let (unit, f) = icosphere(4);
        let v: Vec<Point3<f64>> = unit.iter().map(|u| Point3::from(*u * 0.03)).collect();
        let open: Vec<[u32; 3]> = f
            .into_iter()
            .filter(|t| t.iter().map(|&i| v[i as usize].z).sum::<f64>().abs() > 0.003)
            .collect();
        let Template {
            vertices: rv,
            triangles: rf,
        } = remesh(&v, &open, 0.001, 2000).unwrap();
        assert!(rf.len() <= 2000 && rf.len() > 1800, "{}", rf.len());
        assert!(centroid(&rv).coords.norm() < 2e-4, "{}", centroid(&rv));
        let s = axis_std(&rv);
        // A sphere's surface has per-axis standard deviation r/√3.
        for a in 0..3 {
            assert!((s[a] - 0.03 / 3f64.sqrt()).abs() < 0.03 * 0.05, "{s}");
        }
    }
}
