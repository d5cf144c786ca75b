//! The search region: the patient-specific target uncertainty projected onto the skin
//! tangent plane at the best contact, as its 95% ellipse, with the population spread
//! `Sigma_dc` beside it.
//!
//! # Target covariance
//! With `d = R_ACSᵀ (p_tar − c)` the target's offset from the centroid in ACS axes and
//! `u = R_kᵀ d` in template axes, `p_tar = c + R_ACS R_k (s ⊙ u₀)` moves by
//! `R_ACS R_k (u ⊙ δl)` for a log-scale error `δl`. To first order
//! `Sigma = R_ACS (diag(sigma2_pos) + R_k diag(u² ⊙ sigma2_scale) R_kᵀ) R_ACSᵀ` (`world`
//! axes, m²); at the centroid only `sigma2_pos` remains.
//!
//! # Ellipse
//! `Sigma` is projected orthogonally onto the tangent plane `(t₁, t₂)` at the contact
//! (`t₁` the head direction `e_y` across `n`): `S = Bᵀ Sigma B`. The 95% ellipse of a 2-D
//! Gaussian has semi-axes `sqrt(5.991 λᵢ)` along the eigenvectors of `S` (chi-square, 2
//! degrees of freedom).

use nalgebra::{Matrix3, Point3, Unit, Vector3};
use same_schemas::{Mat3, SearchRegion};

use super::input::OrganView;
use crate::body::Acs;
use crate::convert::vec_to_wire;

/// The 0.95 quantile of the chi-square distribution with 2 degrees of freedom,
/// `−2 ln 0.05`.
pub const CHI2_2DOF_95: f64 = 5.991_464_547_107_979;

/// The largest semi-axis reported, metres (the schema's bound).
pub const MAX_SEMI_AXIS_M: f64 = 10.0;

fn to_wire(m: &Matrix3<f64>) -> Mat3 {
    let s = (m + m.transpose()) * 0.5;
    std::array::from_fn(|i| std::array::from_fn(|j| s[(i, j)]))
}

/// `Sigma` of `p_tar` (see the module), `world` axes, m².
pub fn target_covariance(organ: &OrganView, acs: &Acs, p_tar: &Point3<f64>) -> Matrix3<f64> {
    let r_acs = acs.axes.matrix();
    let r_k = organ.rotation().matrix();
    let u = r_k.transpose() * (r_acs.transpose() * (p_tar - organ.centroid()));
    let scale = Matrix3::from_diagonal(&u.component_mul(&u).component_mul(organ.sigma2_scale()));
    let local = Matrix3::from_diagonal(organ.sigma2_pos()) + r_k * scale * r_k.transpose();
    r_acs * local * r_acs.transpose()
}

/// `Sigma_dc` in `world` axes, m².
pub fn population_covariance(organ: &OrganView, acs: &Acs) -> Matrix3<f64> {
    let r_acs = acs.axes.matrix();
    r_acs * organ.sigma_dc() * r_acs.transpose()
}

/// The 95% ellipse of `covariance` (`world`, m²) on the tangent plane at `center` with outward
/// unit `normal`; `population` is reported beside it.
pub fn search_region(
    center: &Point3<f64>,
    normal: &Unit<Vector3<f64>>,
    covariance: &Matrix3<f64>,
    population: &Matrix3<f64>,
    acs: &Acs,
) -> SearchRegion {
    let n = normal.into_inner();
    let head = acs.axis(1);
    let t1 = Unit::try_new(head - n * n.dot(&head), 1e-6)
        .unwrap_or_else(|| super::candidates::perpendicular_basis(normal).0)
        .into_inner();
    let t2 = n.cross(&t1);
    let (a, b, c) = (
        t1.dot(&(covariance * t1)),
        t1.dot(&(covariance * t2)),
        t2.dot(&(covariance * t2)),
    );
    let mean = 0.5 * (a + c);
    let spread = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = (mean + spread, (mean - spread).max(0.0));
    let phi = 0.5 * (2.0 * b).atan2(a - c);
    let major = t1 * phi.cos() + t2 * phi.sin();
    let semi = |l: f64| (CHI2_2DOF_95 * l.max(0.0)).sqrt().min(MAX_SEMI_AXIS_M);
    SearchRegion {
        center: vec_to_wire(&center.coords),
        normal: vec_to_wire(&n),
        major_axis: vec_to_wire(&major),
        semi_axes_m: [semi(l1), semi(l2)],
        confidence: 0.95,
        covariance: to_wire(covariance),
        population_covariance: to_wire(population),
    }
}
