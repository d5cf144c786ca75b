//! Seed initialization: the forward projection `p_proj`, the first skin intersection of
//! `r_proj(lambda) = p_tar + lambda * a`, `lambda >= 0`, for each access axis `a` (`e_z`
//! in the paper; side entries add `±e_x` and the flank, see [`super::views`]).

use nalgebra::Point3;

use super::skin::{SkinHit, SkinIndex};
use super::views::AccessAxis;

/// The seed `p_proj` of one access axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seed {
    pub axis: AccessAxis,
    /// `p_proj` with its outward normal; `hit.distance_m` is the target's depth along `a`.
    pub hit: SkinHit,
}

/// The seeds of `axes` for the target `p_tar` (`world`), in the order of `axes`; an axis
/// whose ray never meets the skin has no seed.
pub fn seeds(skin: &SkinIndex, p_tar: &Point3<f64>, axes: &[AccessAxis]) -> Vec<Seed> {
    axes.iter()
        .filter_map(|axis| {
            skin.first_hit(p_tar, &axis.direction)
                .map(|hit| Seed { axis: *axis, hit })
        })
        .collect()
}
