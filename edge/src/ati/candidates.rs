//! The local forward-facing hemispherical candidate set `Q` around each seed.
//!
//! # Sampling
//! For a seed `p_proj` at depth `h = |p_proj − p_tar|` along the access axis `a`, rays leave
//! `p_tar` over the spherical cap about `a` of half-angle
//! `theta = min(atan(rho / h), theta_max)` (`rho` the candidate radius,
//! [`AtiConfig::candidate_radius_m`]): the seed ray `a` itself, then `N` directions on a
//! Fibonacci spiral, equal-area in `cos theta` (`cos theta_i = 1 − (1 − cos theta)(i + ½)/N`,
//! azimuth `i · 2.39996…` rad, the golden angle). Each ray's first skin hit `q` is a candidate
//! when it lies within `rho` of `p_proj` and faces the target (`n(q)ᵀ r(q) < 0`). On a flat
//! skin facing `a` the candidates fill the disc of radius `rho` about the seed.
//!
//! Because `q` is hit by a ray from `p_tar`, `r(q)` is exactly the reversed ray direction.
//! A candidate lies within `rho` of the seed, hence within `h + rho` of `p_tar`: each ray's
//! search is bounded there, which gives the same set as unbounded rays.

use nalgebra::{Point3, Unit, Vector3};
use same_schemas::AccessRoute;

use super::config::AtiConfig;
use super::seed::Seed;
use super::skin::SkinIndex;

/// The golden angle `π (3 − √5)`, radians.
const GOLDEN_ANGLE_RAD: f64 = 2.399_963_229_728_653;

/// One skin contact candidate `q`, `world`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkinCandidate {
    /// `q` on the skin, metres.
    pub contact: Point3<f64>,
    /// Outward unit normal `n(q)`.
    pub normal: Unit<Vector3<f64>>,
    /// Unit ray `r(q)` from `q` toward `p_tar`.
    pub ray: Unit<Vector3<f64>>,
    /// `|p_tar − q|`, metres.
    pub depth_m: f64,
    /// The access route of the seed it was sampled around.
    pub route: AccessRoute,
}

/// A deterministic orthonormal pair perpendicular to `a`, built from the world axis least
/// aligned with `a`.
pub fn perpendicular_basis(a: &Unit<Vector3<f64>>) -> (Unit<Vector3<f64>>, Unit<Vector3<f64>>) {
    let k = a.iamin();
    let e = Vector3::ith(k, 1.0);
    let u = Unit::new_normalize(e - a.into_inner() * a.dot(&e));
    let v = Unit::new_normalize(a.cross(&u));
    (u, v)
}

/// The cap half-angle for a seed at depth `depth_m`: `min(atan(rho / depth), theta_max)`.
pub fn cap_half_angle(depth_m: f64, config: &AtiConfig) -> f64 {
    config
        .candidate_radius_m()
        .atan2(depth_m)
        .min(config.max_cap_half_angle_rad())
}

/// The ray directions of one cap: `axis` first, then `samples` spiral directions.
pub fn cap_directions(
    axis: &Unit<Vector3<f64>>,
    half_angle_rad: f64,
    samples: usize,
) -> Vec<Unit<Vector3<f64>>> {
    let (u, v) = perpendicular_basis(axis);
    let one_minus_cos = 1.0 - half_angle_rad.cos();
    let n = samples as f64;
    std::iter::once(*axis)
        .chain((0..samples).map(|i| {
            let fi = i as f64;
            let cos_t = 1.0 - one_minus_cos * (fi + 0.5) / n;
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            let (sin_p, cos_p) = (fi * GOLDEN_ANGLE_RAD).sin_cos();
            Unit::new_normalize(
                axis.into_inner() * cos_t
                    + (u.into_inner() * cos_p + v.into_inner() * sin_p) * sin_t,
            )
        }))
        .collect()
}

/// The candidate set `Q` of the target `p_tar` over all `seeds`, in seed order then cap
/// order (this order breaks score ties).
pub fn candidate_set(
    skin: &SkinIndex,
    p_tar: &Point3<f64>,
    seeds: &[Seed],
    config: &AtiConfig,
) -> Vec<SkinCandidate> {
    let rho = config.candidate_radius_m();
    let mut q = Vec::new();
    for seed in seeds {
        let half = cap_half_angle(seed.hit.distance_m, config);
        // A hit within `rho` of the seed is at most `depth + rho` from `p_tar`: a ray that
        // meets no skin that near gives no candidate, so its search stops there.
        let reach_m = seed.hit.distance_m + rho;
        let directions = cap_directions(&seed.axis.direction, half, config.cap_samples());
        for (i, d) in directions.iter().enumerate() {
            // The first direction is the seed's own axis: its hit is the seed.
            let hit = if i == 0 {
                seed.hit
            } else {
                let Some(hit) = skin.first_hit_within(p_tar, d, reach_m) else {
                    continue;
                };
                hit
            };
            let ray = -*d;
            if (hit.point - seed.hit.point).norm() <= rho && hit.normal.dot(&ray) < 0.0 {
                q.push(SkinCandidate {
                    contact: hit.point,
                    normal: hit.normal,
                    ray,
                    depth_m: hit.distance_m,
                    route: seed.axis.route,
                });
            }
        }
    }
    q
}
