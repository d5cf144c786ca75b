//! ATI parameters, checked when set so that an [`AtiConfig`] is always usable.

use super::error::AtiError;
use same_schemas::limits::MAX_CANDIDATES;

/// ATI parameters. Lengths in metres, angles in radians.
///
/// Built from [`AtiConfig::default`] and the checked `with_*` setters; every value an
/// `AtiConfig` holds is valid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtiConfig {
    k_cand: usize,
    candidate_radius_m: f64,
    max_cap_half_angle_rad: f64,
    cap_samples: usize,
    delta_skel_m: f64,
    max_tilt_rad: f64,
    tcp_offset_m: Option<f64>,
}

impl Default for AtiConfig {
    /// `K_cand = 3` (the paper's experiments), a 60 mm candidate radius, caps of at most 60°
    /// sampled by 64 rays plus the seed, `delta_skel = 10 mm`, a 30° tilt limit, no TCP
    /// offset.
    fn default() -> Self {
        AtiConfig {
            k_cand: 3,
            candidate_radius_m: 0.06,
            max_cap_half_angle_rad: std::f64::consts::FRAC_PI_3,
            cap_samples: 64,
            delta_skel_m: 0.01,
            max_tilt_rad: std::f64::consts::FRAC_PI_6,
            tcp_offset_m: None,
        }
    }
}

fn check(field: &'static str, value: f64, ok: bool, reason: &'static str) -> Result<(), AtiError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(AtiError::Config {
            field,
            value,
            reason,
        })
    }
}

impl AtiConfig {
    /// `K_cand`: candidates kept per target, `1..=MAX_CANDIDATES`.
    pub fn with_k_cand(mut self, k: usize) -> Result<Self, AtiError> {
        let ok = (1..=MAX_CANDIDATES).contains(&k);
        check("k_cand", k as f64, ok, "must be in 1..=64")?;
        self.k_cand = k;
        Ok(self)
    }

    /// The radius `rho` of the candidate neighbourhood around each seed, metres, `(0, 0.5]`.
    pub fn with_candidate_radius_m(mut self, rho: f64) -> Result<Self, AtiError> {
        check(
            "candidate_radius_m",
            rho,
            rho > 0.0 && rho <= 0.5,
            "must be in (0, 0.5] m",
        )?;
        self.candidate_radius_m = rho;
        Ok(self)
    }

    /// The largest half-angle of a candidate cap, radians, `(0, pi/2)`.
    pub fn with_max_cap_half_angle_rad(mut self, angle: f64) -> Result<Self, AtiError> {
        let ok = angle > 0.0 && angle < std::f64::consts::FRAC_PI_2;
        check("max_cap_half_angle_rad", angle, ok, "must be in (0, pi/2)")?;
        self.max_cap_half_angle_rad = angle;
        Ok(self)
    }

    /// Rays per cap besides the seed ray, `1..=4096`.
    pub fn with_cap_samples(mut self, n: usize) -> Result<Self, AtiError> {
        check(
            "cap_samples",
            n as f64,
            (1..=4096).contains(&n),
            "must be in 1..=4096",
        )?;
        self.cap_samples = n;
        Ok(self)
    }

    /// The clearance `delta_skel` at which `s_skel` saturates, metres, `(0, 0.2]`.
    pub fn with_delta_skel_m(mut self, delta: f64) -> Result<Self, AtiError> {
        check(
            "delta_skel_m",
            delta,
            delta > 0.0 && delta <= 0.2,
            "must be in (0, 0.2] m",
        )?;
        self.delta_skel_m = delta;
        Ok(self)
    }

    /// The largest angle between the probe axis and `-n(q)`, radians, `[0, pi/2)`.
    pub fn with_max_tilt_rad(mut self, tilt: f64) -> Result<Self, AtiError> {
        let ok = (0.0..std::f64::consts::FRAC_PI_2).contains(&tilt);
        check("max_tilt_rad", tilt, ok, "must be in [0, pi/2)")?;
        self.max_tilt_rad = tilt;
        Ok(self)
    }

    /// The flange-to-tip distance along the probe axis, metres, `[0, 2]`, reported in
    /// `ProbeInitialization::tcp_offset_m`.
    pub fn with_tcp_offset_m(mut self, offset: f64) -> Result<Self, AtiError> {
        check(
            "tcp_offset_m",
            offset,
            (0.0..=2.0).contains(&offset),
            "must be in [0, 2] m",
        )?;
        self.tcp_offset_m = Some(offset);
        Ok(self)
    }

    /// `K_cand`.
    pub fn k_cand(&self) -> usize {
        self.k_cand
    }

    /// The candidate radius `rho`, metres.
    pub fn candidate_radius_m(&self) -> f64 {
        self.candidate_radius_m
    }

    /// The largest cap half-angle, radians.
    pub fn max_cap_half_angle_rad(&self) -> f64 {
        self.max_cap_half_angle_rad
    }

    /// Rays per cap besides the seed ray.
    pub fn cap_samples(&self) -> usize {
        self.cap_samples
    }

    /// `delta_skel`, metres.
    pub fn delta_skel_m(&self) -> f64 {
        self.delta_skel_m
    }

    /// The tilt limit, radians.
    pub fn max_tilt_rad(&self) -> f64 {
        self.max_tilt_rad
    }

    /// The TCP offset, metres, when configured.
    pub fn tcp_offset_m(&self) -> Option<f64> {
        self.tcp_offset_m
    }
}
