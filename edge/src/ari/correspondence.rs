//! Dense correspondence: non-rigid registration of an organ template onto a subject's organ
//! surface (paper, Methods "Canonical anatomical representation"), so that every instance of
//! an organ shares the template's topology.
//!
//! The template starts where the low-dimensional decomposition puts it (rigid ICP and
//! anisotropic scale, [`initial_placement`]); its vertices `X` then minimise, in coordinates
//! divided by the template's RMS radius `ρ` (so the weights are scale-free),
//!
//! `E = E_chamfer + w_e E_edge + w_n E_normal + w_l E_lap`, with
//!
//! * `E_chamfer = 1/n Σ_i ‖x_i − y_{nn(i)}‖² + 1/m Σ_j ‖y_j − x_{nn(j)}‖²`, bidirectional,
//!   nearest neighbours by a k-d tree ([`kdtree`]), refreshed every [`REFRESH`] iterations;
//! * `E_edge = 1/|E| Σ_(a,b) (‖x_a − x_b‖ − L_ab)² / L̄²`, `L` the initial edge lengths;
//! * `E_normal = 1/|P| Σ_(f,g) (1 − n_f · n_g)` over faces sharing an edge;
//! * `E_lap = 1/n Σ_i ‖δ_i(X) − δ_i(X₀)‖² / L̄²`, `δ_i` the uniform Laplacian
//!   `x_i − mean_{j∈N(i)} x_j` (detail-preserving: the template's own shape costs nothing),
//!
//! by Adam in three stages of decreasing regularisation ([`STAGES`]): a stiff, near-affine
//! fit, then an intermediate one, then the detailed fit. Every step is deterministic: fixed
//! iteration counts, sequential sums in index order.

mod kdtree;

use nalgebra::{Point3, Vector3};

pub use self::kdtree::KdTree;
use super::decompose::{Decomposition, axis_std, centroid};

/// One stage of the curriculum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    pub iterations: usize,
    /// Adam step, in units of `ρ`.
    pub step: f64,
    pub edge: f64,
    pub normal: f64,
    pub laplacian: f64,
}

/// The curriculum: stiff, intermediate, detailed.
pub const STAGES: [Stage; 3] = [
    Stage {
        iterations: 60,
        step: 0.01,
        edge: 0.1,
        normal: 0.02,
        laplacian: 2.0,
    },
    Stage {
        iterations: 60,
        step: 0.005,
        edge: 0.03,
        normal: 0.01,
        laplacian: 1.0,
    },
    Stage {
        iterations: 60,
        step: 0.0025,
        edge: 0.01,
        normal: 0.005,
        laplacian: 0.5,
    },
];

/// Target points of the reverse Chamfer term at most (an even stride over the surface).
pub const TARGET_POINTS: usize = 4000;
/// The nearest neighbours of both Chamfer terms are recomputed every this many iterations
/// (and held in between, as in non-rigid ICP).
pub const REFRESH: usize = 10;

/// A registered template: one vertex per template vertex, in the target's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Registered {
    pub vertices: Vec<Point3<f64>>,
    /// `√(½ (mean d²(X→Y) + mean d²(Y→X)))`, metres: the bidirectional Chamfer RMS.
    pub chamfer_rms: f64,
}

/// The template placed by a decomposition: `c(V_inst) + R ((v − c̄) ⊙ s)`.
pub fn initial_placement(
    template: &[Point3<f64>],
    decomposition: &Decomposition,
    instance_centroid: &Point3<f64>,
) -> Vec<Point3<f64>> {
    let c = centroid(template);
    let s = decomposition.log_scale.map(f64::exp);
    template
        .iter()
        .map(|v| instance_centroid + decomposition.rotation * (v - c).component_mul(&s))
        .collect()
}

/// The mesh structure the regularisers need, from the initial vertices.
struct Topology {
    edges: Vec<(u32, u32)>,
    rest: Vec<f64>,
    /// CSR neighbour lists.
    start: Vec<usize>,
    neighbours: Vec<u32>,
    rest_laplacian: Vec<Vector3<f64>>,
    face_pairs: Vec<(u32, u32)>,
    mean_edge: f64,
}

fn laplacian(x: &[Vector3<f64>], start: &[usize], neighbours: &[u32]) -> Vec<Vector3<f64>> {
    (0..x.len())
        .map(|i| {
            let n = &neighbours[start[i]..start[i + 1]];
            if n.is_empty() {
                return Vector3::zeros();
            }
            let mean = n
                .iter()
                .fold(Vector3::zeros(), |acc, &j| acc + x[j as usize])
                / n.len() as f64;
            x[i] - mean
        })
        .collect()
}

impl Topology {
    fn new(x: &[Vector3<f64>], triangles: &[[u32; 3]]) -> Self {
        let mut directed: Vec<(u32, u32, u32)> = triangles
            .iter()
            .enumerate()
            .flat_map(|(f, t)| {
                [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
                    .map(|(a, b)| (a.min(b), a.max(b), f as u32))
            })
            .collect();
        directed.sort_unstable();
        let mut edges = Vec::new();
        let mut face_pairs = Vec::new();
        let mut i = 0;
        while i < directed.len() {
            let mut j = i;
            while j < directed.len()
                && directed[j].0 == directed[i].0
                && directed[j].1 == directed[i].1
            {
                j += 1;
            }
            edges.push((directed[i].0, directed[i].1));
            if j - i == 2 {
                face_pairs.push((directed[i].2, directed[i + 1].2));
            }
            i = j;
        }
        let rest: Vec<f64> = edges
            .iter()
            .map(|&(a, b)| (x[a as usize] - x[b as usize]).norm())
            .collect();
        let mean_edge = (rest.iter().sum::<f64>() / rest.len().max(1) as f64).max(1e-12);
        let mut count = vec![0usize; x.len() + 1];
        for &(a, b) in &edges {
            count[a as usize + 1] += 1;
            count[b as usize + 1] += 1;
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let start = count.clone();
        let mut fill = count;
        let mut neighbours = vec![0u32; 2 * edges.len()];
        for &(a, b) in &edges {
            neighbours[fill[a as usize]] = b;
            fill[a as usize] += 1;
            neighbours[fill[b as usize]] = a;
            fill[b as usize] += 1;
        }
        let rest_laplacian = laplacian(x, &start, &neighbours);
        Topology {
            edges,
            rest,
            start,
            neighbours,
            rest_laplacian,
            face_pairs,
            mean_edge,
        }
    }
}

/// Adds the gradient of `E_normal` (weight `w`) to `grad`.
fn normal_gradient(
    x: &[Vector3<f64>],
    triangles: &[[u32; 3]],
    pairs: &[(u32, u32)],
    w: f64,
    grad: &mut [Vector3<f64>],
) {
    if pairs.is_empty() || w == 0.0 {
        return;
    }
    let raw: Vec<(Vector3<f64>, f64)> = triangles
        .iter()
        .map(|t| {
            let m =
                (x[t[1] as usize] - x[t[0] as usize]).cross(&(x[t[2] as usize] - x[t[0] as usize]));
            let l = m.norm().max(1e-300);
            (m / l, l)
        })
        .collect();
    let k = -w / pairs.len() as f64;
    // d(n_f · u)/dm_f = (u − (n_f·u) n_f) / |m_f|, then through m = (b − a) × (c − a).
    let add = |f: usize, u: &Vector3<f64>, grad: &mut [Vector3<f64>]| {
        let (n, l) = raw[f];
        let g = (u - n * n.dot(u)) / l * k;
        let [a, b, c] = triangles[f].map(|i| i as usize);
        let gb = (x[c] - x[a]).cross(&g);
        let gc = g.cross(&(x[b] - x[a]));
        grad[b] += gb;
        grad[c] += gc;
        grad[a] -= gb + gc;
    };
    for &(f, g) in pairs {
        let (nf, ng) = (raw[f as usize].0, raw[g as usize].0);
        add(f as usize, &ng, grad);
        add(g as usize, &nf, grad);
    }
}

/// Registers the template (`initial` vertices, already placed, with `triangles`) onto the
/// target surface's points (`target`, same frame, metres) with the [`STAGES`] curriculum.
pub fn register(
    initial: &[Point3<f64>],
    triangles: &[[u32; 3]],
    target: &[Point3<f64>],
) -> Registered {
    register_with(initial, triangles, target, &STAGES)
}

/// [`register`] with another curriculum.
pub fn register_with(
    initial: &[Point3<f64>],
    triangles: &[[u32; 3]],
    target: &[Point3<f64>],
    stages: &[Stage],
) -> Registered {
    let n = initial.len();
    if n == 0 || target.is_empty() {
        return Registered {
            vertices: initial.to_vec(),
            chamfer_rms: f64::INFINITY,
        };
    }
    // Normalised coordinates: centred on the initial centroid, divided by ρ.
    let c0 = centroid(initial);
    let rho = axis_std(initial).norm().max(1e-9);
    let to_norm = |p: &Point3<f64>| (p - c0) / rho;
    let mut x: Vec<Vector3<f64>> = initial.iter().map(to_norm).collect();
    let y: Vec<Point3<f64>> = target.iter().map(|p| Point3::from(to_norm(p))).collect();
    let y_tree = KdTree::new(&y);
    let stride = y.len().div_ceil(TARGET_POINTS).max(1);
    let y_sub: Vec<Point3<f64>> = y.iter().step_by(stride).copied().collect();
    let topo = Topology::new(&x, triangles);
    let l2 = topo.mean_edge * topo.mean_edge;
    let (mut m1, mut m2) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
    let (beta1, beta2, eps) = (0.9f64, 0.999f64, 1e-12);
    let mut t = 0i32;
    let mut grad = vec![Vector3::zeros(); n];
    let (mut forward, mut backward) = (vec![0usize; n], vec![0usize; y_sub.len()]);
    let mut iteration = 0usize;
    for stage in stages {
        for _ in 0..stage.iterations {
            grad.iter_mut().for_each(|g| *g = Vector3::zeros());
            if iteration % REFRESH == 0 {
                let xp: Vec<Point3<f64>> = x.iter().map(|v| Point3::from(*v)).collect();
                for (i, p) in xp.iter().enumerate() {
                    forward[i] = y_tree.nearest(p).map_or(0, |(j, _)| j);
                }
                let x_tree = KdTree::new(&xp);
                for (j, q) in y_sub.iter().enumerate() {
                    backward[j] = x_tree.nearest(q).map_or(0, |(i, _)| i);
                }
            }
            iteration += 1;
            // Chamfer, template to target.
            for (i, &j) in forward.iter().enumerate() {
                grad[i] += (x[i] - y[j].coords) * (2.0 / n as f64);
            }
            // Chamfer, target to template.
            for (q, &i) in y_sub.iter().zip(&backward) {
                grad[i] += (x[i] - q.coords) * (2.0 / y_sub.len() as f64);
            }
            // Edge lengths.
            let ke = 2.0 * stage.edge / (topo.edges.len().max(1) as f64 * l2);
            for (&(a, b), &rest) in topo.edges.iter().zip(&topo.rest) {
                let d = x[a as usize] - x[b as usize];
                let len = d.norm().max(1e-300);
                let g = d * ((len - rest) / len * ke);
                grad[a as usize] += g;
                grad[b as usize] -= g;
            }
            // Laplacian, relative to the initial shape.
            let kl = 2.0 * stage.laplacian / (n as f64 * l2);
            let lap = laplacian(&x, &topo.start, &topo.neighbours);
            for i in 0..n {
                let r = (lap[i] - topo.rest_laplacian[i]) * kl;
                let nb = &topo.neighbours[topo.start[i]..topo.start[i + 1]];
                grad[i] += r;
                let share = r / nb.len().max(1) as f64;
                for &j in nb {
                    grad[j as usize] -= share;
                }
            }
            normal_gradient(&x, triangles, &topo.face_pairs, stage.normal, &mut grad);
            // Adam.
            t += 1;
            let (b1t, b2t) = (1.0 - beta1.powi(t), 1.0 - beta2.powi(t));
            for i in 0..n {
                m1[i] = m1[i] * beta1 + grad[i] * (1.0 - beta1);
                m2[i] = m2[i] * beta2 + grad[i].component_mul(&grad[i]) * (1.0 - beta2);
                let mhat = m1[i] / b1t;
                let vhat = m2[i] / b2t;
                x[i] -= mhat.component_div(&vhat.map(|v| v.sqrt() + eps)) * stage.step;
            }
        }
    }
    let vertices: Vec<Point3<f64>> = x.iter().map(|v| c0 + v * rho).collect();
    Registered {
        chamfer_rms: chamfer_rms(&vertices, target),
        vertices,
    }
}

/// The bidirectional Chamfer RMS of two point sets, metres (the reverse term on at most
/// [`TARGET_POINTS`] target points).
pub fn chamfer_rms(x: &[Point3<f64>], target: &[Point3<f64>]) -> f64 {
    if x.is_empty() || target.is_empty() {
        return f64::INFINITY;
    }
    let (tx, ty) = (KdTree::new(x), KdTree::new(target));
    let forward: f64 = x
        .iter()
        .filter_map(|p| ty.nearest(p).map(|(_, d)| d))
        .sum::<f64>()
        / x.len() as f64;
    let stride = target.len().div_ceil(TARGET_POINTS).max(1);
    let sub: Vec<&Point3<f64>> = target.iter().step_by(stride).collect();
    let backward: f64 = sub
        .iter()
        .filter_map(|q| tx.nearest(q).map(|(_, d)| d))
        .sum::<f64>()
        / sub.len() as f64;
    (0.5 * (forward + backward)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::template::{icosphere, octasphere};

    fn ellipsoid(level: usize, axes: Vector3<f64>) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let (u, f) = octasphere(level);
        (
            u.iter()
                .map(|u| Point3::from(u.component_mul(&axes)))
                .collect(),
            f,
        )
    }

    #[test]
    fn a_sphere_template_recovers_an_ellipsoid() {
        let (sphere, f) = ellipsoid(4, Vector3::repeat(0.04));
        // The target: a differently tessellated ellipsoid, stretched 25 % along y.
        let axes = Vector3::new(0.04, 0.05, 0.035);
        let (unit, _) = icosphere(5);
        let target: Vec<Point3<f64>> = unit
            .iter()
            .map(|u| Point3::from(u.component_mul(&axes)))
            .collect();
        let before = chamfer_rms(&sphere, &target);
        let r = register(&sphere, &f, &target);
        // The floor is the target's own vertex spacing (about 1.3 mm).
        assert!(
            r.chamfer_rms < 0.4 * before,
            "{} vs {before}",
            r.chamfer_rms
        );
        // Every registered vertex lies on the ellipsoid: |(x/a, y/b, z/c)| ≈ 1.
        let worst = r
            .vertices
            .iter()
            .map(|p| (p.coords.component_div(&axes).norm() - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.03, "{worst}");
        assert_eq!(register(&sphere, &f, &target), r, "deterministic");
    }

    #[test]
    fn a_template_on_itself_stays_put() {
        let (v, f) = ellipsoid(3, Vector3::new(0.05, 0.03, 0.02));
        let r = register(&v, &f, &v);
        let moved = v
            .iter()
            .zip(&r.vertices)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(moved < 2e-4, "{moved}");
        assert!(r.chamfer_rms < 1e-4);
    }
}
