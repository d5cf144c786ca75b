//! Seeded perturbations: per-vertex shape noise, depth noise and missing depth.
//!
//! All randomness comes from one ChaCha8 stream per frame (seeded by the caller), drawn in a
//! fixed order, so a seed gives bit-identical frames.

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Number of smooth bumps of the shape noise.
const BUMPS: usize = 48;
/// Radius range of a bump, metres.
const BUMP_RADIUS_M: (f64, f64) = (0.04, 0.12);
/// Side of a square of missing depth pixels.
const HOLE_SIDE_PX: usize = 4;

/// A standard normal sample.
pub(super) fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // `Normal::new(0, 1)` cannot fail.
    Normal::new(0.0, 1.0).map_or(0.0, |n| n.sample(rng))
}

/// Displaces each skin vertex along its normal by a smooth field (a sum of Gaussian bumps of
/// amplitude up to `amplitude_m`) plus white noise of standard deviation `amplitude_m / 4`:
/// shape that no macro parameter of the model can produce.
pub(super) fn shape_noise(
    rng: &mut ChaCha8Rng,
    skin: &[Point3<f64>],
    normals: &[Vector3<f64>],
    amplitude_m: f64,
) -> Vec<Point3<f64>> {
    if amplitude_m <= 0.0 || skin.is_empty() {
        return skin.to_vec();
    }
    let bumps: Vec<(Point3<f64>, f64, f64)> = (0..BUMPS)
        .map(|_| {
            let centre = skin[rng.random_range(0..skin.len())];
            let radius = rng.random_range(BUMP_RADIUS_M.0..BUMP_RADIUS_M.1);
            let height = rng.random_range(-1.0..1.0) * amplitude_m;
            (centre, radius, height)
        })
        .collect();
    skin.iter()
        .zip(normals)
        .map(|(p, n)| {
            let smooth: f64 = bumps
                .iter()
                .map(|(c, r, h)| h * (-(p - c).norm_squared() / (2.0 * r * r)).exp())
                .sum();
            let white = gaussian(rng) * amplitude_m / 4.0;
            p + n * (smooth.clamp(-amplitude_m, amplitude_m) + white)
        })
        .collect()
}

/// Adds Gaussian noise of `sigma_m` to every valid depth (metres, `None` = no return).
pub(super) fn depth_noise(rng: &mut ChaCha8Rng, depth: &mut [Option<f64>], sigma_m: f64) {
    if sigma_m <= 0.0 {
        return;
    }
    for z in depth.iter_mut().flatten() {
        *z += gaussian(rng) * sigma_m;
    }
}

/// Removes depth in `HOLE_SIDE_PX`-square holes until about `fraction` of the pixels with
/// depth have none; returns how many pixels lost their depth.
pub(super) fn drop_depth(
    rng: &mut ChaCha8Rng,
    depth: &mut [Option<f64>],
    width: usize,
    fraction: f64,
) -> usize {
    let valid = depth.iter().filter(|z| z.is_some()).count();
    let goal = (valid as f64 * fraction).round() as usize;
    let height = depth.len() / width.max(1);
    if goal == 0 || width < HOLE_SIDE_PX || height < HOLE_SIDE_PX {
        return 0;
    }
    let mut dropped = 0;
    // Bounded: each try is a random square; squares over empty pixels drop nothing.
    for _ in 0..depth.len() {
        if dropped >= goal {
            break;
        }
        let u0 = rng.random_range(0..=width - HOLE_SIDE_PX);
        let v0 = rng.random_range(0..=height - HOLE_SIDE_PX);
        for v in v0..v0 + HOLE_SIDE_PX {
            for u in u0..u0 + HOLE_SIDE_PX {
                if depth[v * width + u].take().is_some() {
                    dropped += 1;
                }
            }
        }
    }
    dropped
}
