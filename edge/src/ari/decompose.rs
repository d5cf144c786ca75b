//! Low-dimensional decomposition of one organ instance against its template (paper, Methods
//! "Low-dimensional organ representation"): rotation `R_ik` (Kabsch), centroid displacement
//! `Δc_ik` and anisotropic log-scale `ℓ_ik`, all in the subject's ACS.
//!
//! The paper aligns topology-consistent instances after a non-rigid template registration:
//! [`decompose_registered`] takes such an instance (the template registered onto the
//! subject by [`correspondence`](super::correspondence), one vertex per template vertex) and
//! solves Kabsch on the known pairs. Without a registration ([`decompose`]: the bone groups,
//! and the initialisation of the registration itself) correspondences come from rigid ICP:
//! each template vertex is paired with its nearest instance vertex (a k-d tree) and Kabsch
//! is re-solved until the RMSE settles. The rest follows the paper's equations:
//!
//! * Kabsch: `R, t = argmin ‖V_temp Rᵀ + t − V_inst‖_F` over paired rows;
//! * `Δc = c(V_inst) − c(V_temp)`, `c` the vertex centroid;
//! * `Ṽ = (V_inst − t) R`, `s = Std_axis(Ṽ − c(Ṽ)) / (Std_axis(V_temp − c(V_temp)) + ε)`,
//!   `ℓ = log s` (per template axis).

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

use super::correspondence::KdTree;
use super::error::AriError;

/// `ε` of the scale ratio, metres.
pub const SCALE_EPSILON_M: f64 = 1e-9;
/// Points of each mesh used for ICP correspondences (an even stride over the vertices).
pub const ICP_POINTS: usize = 600;
/// ICP iterations at most.
pub const ICP_MAX_ITERATIONS: usize = 40;
/// ICP stops when the RMSE changes by less than this, metres.
pub const ICP_TOLERANCE_M: f64 = 1e-7;

/// A rigid transform in the paper's notation: `v ↦ v Rᵀ + t` on row vectors (`R v + t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    pub rotation: Rotation3<f64>,
    pub translation: Vector3<f64>,
}

impl Rigid {
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        self.rotation * p + self.translation
    }
}

/// The vertex centroid `c(V)`.
pub fn centroid(points: &[Point3<f64>]) -> Point3<f64> {
    let sum = points
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords);
    Point3::from(sum / points.len().max(1) as f64)
}

/// The axis-wise (population) standard deviation of `points` about their centroid.
pub fn axis_std(points: &[Point3<f64>]) -> Vector3<f64> {
    let c = centroid(points);
    let var = points.iter().fold(Vector3::zeros(), |acc, p| {
        acc + (p - c).component_mul(&(p - c))
    }) / points.len().max(1) as f64;
    var.map(f64::sqrt)
}

/// Kabsch: the proper rotation and translation minimising `Σ ‖R p_i + t − q_i‖²` over paired
/// points (at least three, not all collinear for a unique answer).
pub fn kabsch(p: &[Point3<f64>], q: &[Point3<f64>]) -> Result<Rigid, AriError> {
    if p.len() != q.len() || p.len() < 3 {
        return Err(AriError::Training {
            organ: String::new(),
            message: format!("Kabsch needs ≥ 3 pairs, got {} and {}", p.len(), q.len()),
        });
    }
    let (cp, cq) = (centroid(p), centroid(q));
    let h = p.iter().zip(q).fold(Matrix3::zeros(), |acc, (a, b)| {
        acc + (a - cp) * (b - cq).transpose()
    });
    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(AriError::Training {
            organ: String::new(),
            message: "Kabsch SVD did not converge".into(),
        });
    };
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rotation = Rotation3::from_matrix_unchecked(r);
    Ok(Rigid {
        rotation,
        translation: cq.coords - rotation * cp.coords,
    })
}

/// Every `stride`-th point, so that at most `max` remain (deterministic).
pub fn subsample(points: &[Point3<f64>], max: usize) -> Vec<Point3<f64>> {
    let stride = points.len().div_ceil(max.max(1)).max(1);
    points.iter().step_by(stride).copied().collect()
}

/// Rigid ICP of `template` onto `instance`, started from the centroid offset; returns the
/// transform and the RMSE of the final correspondences (metres).
pub fn icp(template: &[Point3<f64>], instance: &[Point3<f64>]) -> Result<(Rigid, f64), AriError> {
    let t = subsample(template, ICP_POINTS);
    let s = subsample(instance, ICP_POINTS);
    if t.len() < 3 || s.is_empty() {
        return Err(AriError::Training {
            organ: String::new(),
            message: "ICP needs at least 3 template and 1 instance points".into(),
        });
    }
    let mut rigid = Rigid {
        rotation: Rotation3::identity(),
        translation: centroid(&s) - centroid(&t),
    };
    let tree = KdTree::new(&s);
    let nearest = |p: &Point3<f64>| tree.nearest(p).map_or(*p, |(i, _)| s[i]);
    let mut pairs = Vec::with_capacity(t.len());
    let mut previous = f64::INFINITY;
    let mut rmse = f64::INFINITY;
    for _ in 0..ICP_MAX_ITERATIONS {
        pairs.clear();
        pairs.extend(t.iter().map(|p| nearest(&rigid.apply(p))));
        rigid = kabsch(&t, &pairs)?;
        rmse = (t
            .iter()
            .zip(&pairs)
            .map(|(p, q)| (rigid.apply(p) - q).norm_squared())
            .sum::<f64>()
            / t.len() as f64)
            .sqrt();
        if (previous - rmse).abs() < ICP_TOLERANCE_M {
            break;
        }
        previous = rmse;
    }
    Ok((rigid, rmse))
}

/// Instance points sampled for [`correspondences`] (an even stride over the vertices).
pub const CORRESPONDENCE_POINTS: usize = 4 * ICP_POINTS;

/// The point-distribution-model correspondence of `instance` to `template`: after rigid
/// ICP, each template vertex is paired with the nearest of [`CORRESPONDENCE_POINTS`]
/// instance vertices; one point per template vertex, in the instance's frame.
pub fn correspondences(
    template: &[Point3<f64>],
    instance: &[Point3<f64>],
) -> Result<Vec<Point3<f64>>, AriError> {
    let (rigid, _) = icp(template, instance)?;
    let s = subsample(instance, CORRESPONDENCE_POINTS);
    let tree = KdTree::new(&s);
    Ok(template
        .iter()
        .map(|p| {
            let q = rigid.apply(p);
            tree.nearest(&q).map_or(q, |(i, _)| s[i])
        })
        .collect())
}

/// The template an organ is decomposed against, in the reference ACS (`V_temp^local`).
#[derive(Debug, Clone, PartialEq)]
pub struct TemplateStats {
    /// `c(V_temp^local)`, metres.
    pub centroid: Point3<f64>,
    /// `Std_axis(V_temp^local − c)`, metres.
    pub std: Vector3<f64>,
}

impl TemplateStats {
    pub fn of(vertices: &[Point3<f64>]) -> Self {
        TemplateStats {
            centroid: centroid(vertices),
            std: axis_std(vertices),
        }
    }
}

/// `{Δc, R, ℓ}` of one organ instance, with the alignment RMSE for quality control.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decomposition {
    /// `Δc = c(V_inst) − c(V_temp)`, ACS axes, metres.
    pub delta_c: Vector3<f64>,
    /// `R_ik`: template axes to the instance (column convention `R v`).
    pub rotation: Rotation3<f64>,
    /// `ℓ = log s` per template axis.
    pub log_scale: Vector3<f64>,
    /// RMSE of the rigid alignment, metres.
    pub rmse: f64,
}

impl Decomposition {
    /// The volume ratio `Π s` used by the outlier filter.
    pub fn volume_ratio(&self) -> f64 {
        self.log_scale.sum().exp()
    }
}

/// Decomposes an instance (vertices in the subject's ACS) against the template (vertices in
/// the reference ACS).
pub fn decompose(
    template: &[Point3<f64>],
    stats: &TemplateStats,
    instance: &[Point3<f64>],
) -> Result<Decomposition, AriError> {
    let (rigid, rmse) = icp(template, instance)?;
    aligned_decomposition(stats, &rigid, rmse, instance, "instance")
}

/// `Δc`, `R` and `ℓ` of `instance` (subject's ACS) once `rigid` aligns the template to it.
fn aligned_decomposition(
    stats: &TemplateStats,
    rigid: &Rigid,
    rmse: f64,
    instance: &[Point3<f64>],
    what: &str,
) -> Result<Decomposition, AriError> {
    let aligned: Vec<Point3<f64>> = instance
        .iter()
        .map(|v| rigid.rotation.inverse() * (v - rigid.translation))
        .collect();
    let s = axis_std(&aligned).component_div(&stats.std.add_scalar(SCALE_EPSILON_M));
    if s.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return Err(AriError::Training {
            organ: String::new(),
            message: format!("degenerate {what}: axis scales {s:?}"),
        });
    }
    Ok(Decomposition {
        delta_c: centroid(instance) - stats.centroid,
        rotation: rigid.rotation,
        log_scale: s.map(f64::ln),
        rmse,
    })
}

/// Decomposes a registered instance (one vertex per template vertex, in the subject's ACS)
/// against the template: Kabsch on the known pairs, then the same `Δc` and `ℓ` as
/// [`decompose`]; the RMSE is that of the rigid alignment of the pairs.
pub fn decompose_registered(
    template: &[Point3<f64>],
    stats: &TemplateStats,
    registered: &[Point3<f64>],
) -> Result<Decomposition, AriError> {
    let rigid = kabsch(template, registered)?;
    let rmse = (template
        .iter()
        .zip(registered)
        .map(|(p, q)| (rigid.apply(p) - q).norm_squared())
        .sum::<f64>()
        / template.len() as f64)
        .sqrt();
    aligned_decomposition(stats, &rigid, rmse, registered, "registered instance")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// An asymmetric point cloud: a box lattice with distinct side lengths, metres.
    pub(crate) fn lattice() -> Vec<Point3<f64>> {
        let mut v = Vec::new();
        for i in 0..6 {
            for j in 0..4 {
                for k in 0..3 {
                    v.push(Point3::new(
                        0.02 * i as f64,
                        0.012 * j as f64 + 0.001 * (i * i) as f64,
                        0.008 * k as f64,
                    ));
                }
            }
        }
        v
    }

    #[test]
    fn kabsch_recovers_a_known_rotation() {
        let p = lattice();
        let r = Rotation3::from(UnitQuaternion::from_euler_angles(0.4, -0.3, 1.1));
        let t = Vector3::new(0.1, -0.2, 0.3);
        let q: Vec<_> = p.iter().map(|x| r * x + t).collect();
        let fit = kabsch(&p, &q).unwrap();
        assert!((fit.rotation.matrix() - r.matrix()).norm() < 1e-12);
        assert!((fit.translation - t).norm() < 1e-12);
        assert!((fit.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn kabsch_never_returns_a_reflection() {
        let p = lattice();
        let q: Vec<_> = p.iter().map(|x| Point3::new(-x.x, x.y, x.z)).collect();
        let fit = kabsch(&p, &q).unwrap();
        assert!((fit.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rigidly_moved_instance_gives_its_rotation_and_shift() {
        let template = lattice();
        let stats = TemplateStats::of(&template);
        let r = Rotation3::from_euler_angles(0.05, -0.04, 0.08);
        let shift = Vector3::new(0.01, -0.02, 0.005);
        let instance: Vec<_> = template
            .iter()
            .map(|p| stats.centroid + r * (p - stats.centroid) + shift)
            .collect();
        let d = decompose(&template, &stats, &instance).unwrap();
        assert!((d.delta_c - shift).norm() < 1e-12);
        assert!((d.rotation.matrix() - r.matrix()).norm() < 1e-9);
        assert!(d.log_scale.norm() < 1e-6, "{:?}", d.log_scale);
        assert!(d.rmse < 1e-9);
    }

    /// An icosphere-3 ellipsoid of semi-axes 80, 50 and 30 mm, with its statistics.
    fn ellipsoid() -> (Vec<Point3<f64>>, TemplateStats) {
        let (unit, _) = crate::ari::template::icosphere(3);
        let axes = Vector3::new(0.08, 0.05, 0.03);
        let template: Vec<_> = unit
            .iter()
            .map(|u| Point3::from(u.component_mul(&axes)))
            .collect();
        let stats = TemplateStats::of(&template);
        (template, stats)
    }

    #[test]
    fn scaled_ellipsoid_gives_its_log_scale() {
        let (template, stats) = ellipsoid();
        let scale = Vector3::new(1.2, 0.9, 1.1);
        let instance: Vec<_> = template
            .iter()
            .map(|p| Point3::from(p.coords.component_mul(&scale)))
            .collect();
        let d = decompose(&template, &stats, &instance).unwrap();
        // Up to the ε of the scale ratio (≈ 1e-9 m / σ).
        assert!(
            (d.log_scale - scale.map(f64::ln)).norm() < 1e-3,
            "{:?}",
            d.log_scale
        );
        assert!((d.volume_ratio() - scale.product()).abs() < 1e-3);
    }

    #[test]
    fn correspondences_of_a_moved_copy_are_the_moved_vertices() {
        let template = lattice();
        let r = Rotation3::from_euler_angles(0.03, -0.02, 0.05);
        let shift = Vector3::new(0.004, -0.003, 0.002);
        let instance: Vec<_> = template.iter().map(|p| r * p + shift).collect();
        let pairs = correspondences(&template, &instance).unwrap();
        for (p, q) in template.iter().zip(&pairs) {
            assert!((r * p + shift - q).norm() < 1e-9);
        }
    }

    #[test]
    fn a_registered_instance_gives_its_rotation_shift_and_scale() {
        let (template, stats) = ellipsoid();
        let r = Rotation3::from_euler_angles(0.3, -0.2, 0.5);
        let scale = Vector3::new(1.2, 0.9, 1.1);
        let shift = Vector3::new(0.01, -0.02, 0.03);
        let registered: Vec<_> = template
            .iter()
            .map(|p| r * Point3::from(p.coords.component_mul(&scale)) + shift)
            .collect();
        let d = decompose_registered(&template, &stats, &registered).unwrap();
        assert!((d.rotation.matrix() - r.matrix()).norm() < 1e-9);
        assert!((d.delta_c - shift).norm() < 1e-12);
        assert!((d.log_scale - scale.map(f64::ln)).norm() < 1e-6);
    }

    #[test]
    fn identical_instance_has_zero_descriptors() {
        let template = lattice();
        let stats = TemplateStats::of(&template);
        let d = decompose(&template, &stats, &template).unwrap();
        assert!(d.delta_c.norm() < 1e-15);
        // Only the ε of the scale ratio remains.
        assert!(d.log_scale.norm() < 1e-6);
        assert!(d.rmse < 1e-12);
        assert!((d.rotation.matrix() - Matrix3::identity()).norm() < 1e-9);
    }
}
