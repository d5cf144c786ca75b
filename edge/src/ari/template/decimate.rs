//! Deterministic mesh simplification by quadric edge collapse (Garland & Heckbert,
//! "Surface simplification using quadric error metrics", SIGGRAPH 1997).
//!
//! Every vertex carries the sum of the area-weighted plane quadrics of its faces; an edge
//! `(a, b)` costs `x̄ᵀ (Q_a + Q_b) x̄` at the position `x` that minimises it (the better
//! endpoint or the midpoint when that 3×3 system is singular). Edges are collapsed cheapest
//! first, ties broken by the vertex pair, into the lower-numbered vertex, until at most the
//! target number of faces remain. A collapse is skipped when it would break the manifold
//! (the two endpoints must share exactly two neighbours), touch a boundary, or flip or
//! degenerate a face. The same input always gives the same output.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use nalgebra::{Matrix3, Matrix4, Point3, Vector3, Vector4};

/// A face whose normal turns by more than this (cosine) in a collapse blocks it.
const MIN_NORMAL_COSINE: f64 = 0.2;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Cost(f64);

impl Eq for Cost {}

impl PartialOrd for Cost {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Cost {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// A candidate collapse: cost, the vertex pair (`a < b`) and their generations when queued.
type Candidate = Reverse<(Cost, u32, u32, u32, u32)>;

struct Decimator {
    pos: Vec<Vector3<f64>>,
    quadric: Vec<Matrix4<f64>>,
    faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    vertex_faces: Vec<Vec<u32>>,
    alive: Vec<bool>,
    boundary: Vec<bool>,
    generation: Vec<u32>,
    heap: BinaryHeap<Candidate>,
}

fn face_normal(p: [&Vector3<f64>; 3]) -> Vector3<f64> {
    (p[1] - p[0]).cross(&(p[2] - p[0]))
}

impl Decimator {
    fn new(vertices: &[Point3<f64>], triangles: &[[u32; 3]]) -> Self {
        let n = vertices.len();
        let pos: Vec<Vector3<f64>> = vertices.iter().map(|p| p.coords).collect();
        let mut quadric = vec![Matrix4::zeros(); n];
        let mut vertex_faces = vec![Vec::new(); n];
        let mut faces = Vec::with_capacity(triangles.len());
        for t in triangles {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                continue;
            }
            let m = face_normal(t.map(|i| &pos[i as usize]));
            let area2 = m.norm();
            if area2 <= 0.0 {
                continue;
            }
            let normal = m / area2;
            let plane = Vector4::new(
                normal.x,
                normal.y,
                normal.z,
                -normal.dot(&pos[t[0] as usize]),
            );
            let k = plane * plane.transpose() * (0.5 * area2);
            let f = faces.len() as u32;
            for &i in t {
                quadric[i as usize] += k;
                vertex_faces[i as usize].push(f);
            }
            faces.push(*t);
        }
        // Boundary vertices: those on an edge used by a single face.
        let mut edges: Vec<(u32, u32)> = faces
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        edges.sort_unstable();
        let mut boundary = vec![false; n];
        let mut i = 0;
        while i < edges.len() {
            let mut j = i;
            while j < edges.len() && edges[j] == edges[i] {
                j += 1;
            }
            if j - i != 2 {
                boundary[edges[i].0 as usize] = true;
                boundary[edges[i].1 as usize] = true;
            }
            i = j;
        }
        let face_alive = vec![true; faces.len()];
        let mut d = Decimator {
            pos,
            quadric,
            faces,
            face_alive,
            vertex_faces,
            alive: vec![true; n],
            boundary,
            generation: vec![0; n],
            heap: BinaryHeap::new(),
        };
        edges.dedup();
        for (a, b) in edges {
            d.push(a, b);
        }
        d
    }

    /// The best position of a collapse of `(a, b)` and its quadric cost.
    fn optimum(&self, a: u32, b: u32) -> (Vector3<f64>, f64) {
        let q = self.quadric[a as usize] + self.quadric[b as usize];
        let cost = |x: &Vector3<f64>| {
            let h = Vector4::new(x.x, x.y, x.z, 1.0);
            (h.transpose() * q * h)[0].max(0.0)
        };
        let m: Matrix3<f64> = q.fixed_view::<3, 3>(0, 0).into_owned();
        let rhs = -q.fixed_view::<3, 1>(0, 3).into_owned();
        let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
        let scale = (pa - pb).norm().max(1e-12);
        let mut best = [pa, pb, (pa + pb) * 0.5]
            .into_iter()
            .map(|x| (x, cost(&x)))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap_or((pa, 0.0));
        if m.determinant().abs() > 1e-18 * m.norm().powi(3).max(f64::MIN_POSITIVE) {
            if let Some(x) = m.lu().solve(&rhs) {
                // Keep the optimum near the edge: far solutions come from near-flat regions.
                if (x - (pa + pb) * 0.5).norm() < 2.0 * scale {
                    let c = cost(&x);
                    if c < best.1 {
                        best = (x, c);
                    }
                }
            }
        }
        best
    }

    fn push(&mut self, a: u32, b: u32) {
        let (a, b) = (a.min(b), a.max(b));
        if self.boundary[a as usize] || self.boundary[b as usize] {
            return;
        }
        let (_, cost) = self.optimum(a, b);
        self.heap.push(Reverse((
            Cost(cost),
            a,
            b,
            self.generation[a as usize],
            self.generation[b as usize],
        )));
    }

    fn neighbours(&self, v: u32) -> Vec<u32> {
        let mut n: Vec<u32> = self.vertex_faces[v as usize]
            .iter()
            .filter(|&&f| self.face_alive[f as usize])
            .flat_map(|&f| self.faces[f as usize])
            .filter(|&w| w != v)
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    /// Whether moving `a` and `b` to `x` keeps every surviving face oriented and non-degenerate.
    fn keeps_orientation(&self, a: u32, b: u32, x: &Vector3<f64>) -> bool {
        for &v in &[a, b] {
            for &f in &self.vertex_faces[v as usize] {
                if !self.face_alive[f as usize] {
                    continue;
                }
                let t = self.faces[f as usize];
                if t.contains(&a) && t.contains(&b) {
                    continue;
                }
                let old = t.map(|i| self.pos[i as usize]);
                let new = t.map(|i| {
                    if i == a || i == b {
                        *x
                    } else {
                        self.pos[i as usize]
                    }
                });
                let (n0, n1) = (
                    face_normal([&old[0], &old[1], &old[2]]),
                    face_normal([&new[0], &new[1], &new[2]]),
                );
                let (l0, l1) = (n0.norm(), n1.norm());
                if l1 <= 1e-14 * l0.max(f64::MIN_POSITIVE)
                    || n0.dot(&n1) < MIN_NORMAL_COSINE * l0 * l1
                {
                    return false;
                }
            }
        }
        true
    }

    /// Collapses `b` into `a` at `x`; returns the number of faces removed.
    fn collapse(&mut self, a: u32, b: u32, x: Vector3<f64>) -> usize {
        let mut removed = 0;
        let b_faces = std::mem::take(&mut self.vertex_faces[b as usize]);
        for f in b_faces {
            if !self.face_alive[f as usize] {
                continue;
            }
            let t = &mut self.faces[f as usize];
            if t.contains(&a) {
                self.face_alive[f as usize] = false;
                removed += 1;
            } else {
                for i in t.iter_mut() {
                    if *i == b {
                        *i = a;
                    }
                }
                self.vertex_faces[a as usize].push(f);
            }
        }
        let alive = &self.face_alive;
        self.vertex_faces[a as usize].retain(|&f| alive[f as usize]);
        self.pos[a as usize] = x;
        let qb = self.quadric[b as usize];
        self.quadric[a as usize] += qb;
        self.alive[b as usize] = false;
        self.generation[a as usize] += 1;
        for n in self.neighbours(a) {
            self.push(a, n);
        }
        removed
    }

    fn run(&mut self, target_faces: usize) {
        let mut faces = self.faces.len();
        while faces > target_faces {
            let Some(Reverse((_, a, b, ga, gb))) = self.heap.pop() else {
                break;
            };
            let valid = self.alive[a as usize]
                && self.alive[b as usize]
                && self.generation[a as usize] == ga
                && self.generation[b as usize] == gb;
            if !valid {
                continue;
            }
            let (na, nb) = (self.neighbours(a), self.neighbours(b));
            if !na.contains(&b) {
                continue;
            }
            let shared: Vec<u32> = na
                .iter()
                .copied()
                .filter(|v| nb.binary_search(v).is_ok())
                .collect();
            // The link condition, and no vertex left with fewer than three neighbours.
            let thin = shared.len() != 2
                || na.len() + nb.len() < 7
                || shared.iter().any(|&s| self.neighbours(s).len() <= 3);
            if thin {
                continue;
            }
            let (x, _) = self.optimum(a, b);
            if !self.keeps_orientation(a, b, &x) {
                continue;
            }
            faces -= self.collapse(a, b, x);
        }
    }

    fn finish(self) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let mut index = vec![u32::MAX; self.pos.len()];
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for (t, _) in self
            .faces
            .iter()
            .zip(&self.face_alive)
            .filter(|(_, alive)| **alive)
        {
            triangles.push(t.map(|i| {
                if index[i as usize] == u32::MAX {
                    index[i as usize] = vertices.len() as u32;
                    vertices.push(Point3::from(self.pos[i as usize]));
                }
                index[i as usize]
            }));
        }
        (vertices, triangles)
    }
}

/// Simplifies a triangle mesh to at most `target_faces` faces (fewer collapses when no valid
/// one is left). Vertices are renumbered in order of first use by the surviving faces.
pub fn decimate(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    target_faces: usize,
) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    let mut d = Decimator::new(vertices, triangles);
    d.run(target_faces);
    d.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::template::icosphere;

    fn closed(triangles: &[[u32; 3]]) -> bool {
        let mut edges: Vec<(u32, u32)> = triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .collect();
        edges.sort_unstable();
        // Every directed edge once, and its reverse present: closed and consistently oriented.
        edges.windows(2).all(|w| w[0] != w[1])
            && edges
                .iter()
                .all(|&(a, b)| edges.binary_search(&(b, a)).is_ok())
    }

    #[test]
    fn a_sphere_simplifies_to_a_closed_sphere_of_the_target_size() {
        let (unit, f) = icosphere(4);
        let v: Vec<Point3<f64>> = unit.iter().map(|u| Point3::from(*u * 0.05)).collect();
        let (dv, df) = decimate(&v, &f, 1000);
        assert!((980..=1000).contains(&df.len()), "{}", df.len());
        assert_eq!(dv.len(), df.len() / 2 + 2, "Euler characteristic 2");
        assert!(closed(&df));
        for p in &dv {
            assert!(
                (p.coords.norm() - 0.05).abs() < 0.05 * 0.02,
                "{}",
                p.coords.norm()
            );
        }
        assert_eq!(decimate(&v, &f, 1000), (dv, df), "deterministic");
    }

    #[test]
    fn a_flat_region_collapses_without_moving_off_the_plane() {
        // A closed box (cube) subdivided: its faces are planes, so vertices stay on them.
        let (unit, f) = icosphere(3);
        let v: Vec<Point3<f64>> = unit
            .iter()
            .map(|u| Point3::from(*u / u.abs().max()))
            .collect();
        let (dv, df) = decimate(&v, &f, 200);
        assert!(df.len() <= 200 && closed(&df));
        for p in &dv {
            assert!((p.coords.abs().max() - 1.0).abs() < 0.1, "{p}");
        }
    }
}
