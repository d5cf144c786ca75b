//! Isosurface extraction from a smoothed mask: Marching Cubes (Lorensen & Cline 1987) in its
//! tetrahedral form.
//!
//! Each grid cube is split into the six tetrahedra of the Kuhn triangulation that share the
//! cube's main diagonal (corner `0 = (0,0,0)` to `7 = (1,1,1)`, corner `c = x + 2y + 4z`).
//! Neighbouring cubes split their shared faces the same way, so the surface is watertight
//! and has no ambiguous cases (the classic 256-case table is not needed). Inside is
//! `value > iso`; each tetrahedron with one or three inside corners yields one triangle, two
//! inside corners a quad (two triangles). Vertices lie on grid edges by linear interpolation
//! and are shared between cells (keyed by their edge), triangles face away from the inside.

use std::collections::HashMap;

use nalgebra::{Point3, Vector3};

use super::volume::Mask;

/// The six tetrahedra of a cube, as cube-corner indices.
const TETRAHEDRA: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// An extracted surface in (fractional) voxel indices of the mask's volume.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IsoSurface {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

struct Builder<'m> {
    mask: &'m Mask,
    iso: f32,
    edges: HashMap<(usize, usize), u32>,
    out: IsoSurface,
}

impl Builder<'_> {
    fn position(&self, v: usize) -> Vector3<f64> {
        let [nx, ny, _] = self.mask.dims;
        let o = self.mask.origin;
        Vector3::new(
            (v % nx) as f64 + o[0],
            ((v / nx) % ny) as f64 + o[1],
            (v / (nx * ny)) as f64 + o[2],
        )
    }

    fn edge_vertex(&mut self, a: usize, b: usize) -> u32 {
        let key = (a.min(b), a.max(b));
        if let Some(&i) = self.edges.get(&key) {
            return i;
        }
        let (va, vb) = (self.mask.values[key.0], self.mask.values[key.1]);
        let t = f64::from((self.iso - va) / (vb - va)).clamp(0.0, 1.0);
        let p = self.position(key.0) * (1.0 - t) + self.position(key.1) * t;
        let i = self.out.vertices.len() as u32;
        self.out.vertices.push(Point3::from(p));
        self.edges.insert(key, i);
        i
    }

    /// Emits triangle `t`, flipped if needed so that it faces along `outward`.
    fn emit(&mut self, mut t: [u32; 3], outward: &Vector3<f64>) {
        let p = t.map(|i| self.out.vertices[i as usize]);
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        if n.norm_squared() <= 1e-24 {
            return;
        }
        if n.dot(outward) < 0.0 {
            t.swap(1, 2);
        }
        self.out.triangles.push(t);
    }

    fn tetrahedron(&mut self, corners: [usize; 4]) {
        let inside: Vec<usize> = corners
            .iter()
            .copied()
            .filter(|&c| self.mask.values[c] > self.iso)
            .collect();
        let outside: Vec<usize> = corners
            .iter()
            .copied()
            .filter(|&c| self.mask.values[c] <= self.iso)
            .collect();
        if inside.is_empty() || outside.is_empty() {
            return;
        }
        let mean = |s: &[usize]| {
            s.iter().map(|&c| self.position(c)).sum::<Vector3<f64>>() / s.len() as f64
        };
        let outward = mean(&outside) - mean(&inside);
        match (inside.as_slice(), outside.as_slice()) {
            ([a], [b, c, d]) | ([b, c, d], [a]) => {
                let t = [
                    self.edge_vertex(*a, *b),
                    self.edge_vertex(*a, *c),
                    self.edge_vertex(*a, *d),
                ];
                self.emit(t, &outward);
            }
            ([a, b], [c, d]) => {
                let (ac, ad, bd, bc) = (
                    self.edge_vertex(*a, *c),
                    self.edge_vertex(*a, *d),
                    self.edge_vertex(*b, *d),
                    self.edge_vertex(*b, *c),
                );
                self.emit([ac, ad, bd], &outward);
                self.emit([ac, bd, bc], &outward);
            }
            _ => {}
        }
    }
}

/// The isosurface `value = iso` of `mask`.
pub fn extract(mask: &Mask, iso: f32) -> IsoSurface {
    let [nx, ny, nz] = mask.dims;
    let mut b = Builder {
        mask,
        iso,
        edges: HashMap::new(),
        out: IsoSurface::default(),
    };
    for k in 0..nz.saturating_sub(1) {
        for j in 0..ny.saturating_sub(1) {
            for i in 0..nx.saturating_sub(1) {
                let corner: [usize; 8] = std::array::from_fn(|c| {
                    mask.index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1))
                });
                for tet in TETRAHEDRA {
                    b.tetrahedron(tet.map(|c| corner[c]));
                }
            }
        }
    }
    b.out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball(n: usize, radius: f64) -> Mask {
        let c = (n - 1) as f64 / 2.0;
        let mut values = Vec::with_capacity(n * n * n);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let d =
                        ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2))
                            .sqrt();
                    values.push((radius - d + 0.5).clamp(0.0, 1.0) as f32);
                }
            }
        }
        Mask {
            dims: [n; 3],
            values,
            origin: [0.0; 3],
        }
    }

    #[test]
    fn a_ball_gives_a_closed_outward_sphere() {
        let s = extract(&ball(16, 5.0), 0.5);
        assert!(!s.triangles.is_empty());
        // Closed: every edge is shared by exactly two triangles with opposite directions.
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &s.triangles {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        assert!(edges.values().all(|&v| v == 0));
        // Outward: positive signed volume close to the ball's.
        let volume: f64 = s
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| s.vertices[i as usize].coords);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        let want = 4.0 / 3.0 * std::f64::consts::PI * 125.0;
        assert!((volume - want).abs() / want < 0.05, "{volume} vs {want}");
        let c = Vector3::repeat(7.5);
        for v in &s.vertices {
            assert!(((v.coords - c).norm() - 5.0).abs() < 0.6);
        }
    }
}
