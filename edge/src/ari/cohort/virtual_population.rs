//! A labelled, seeded virtual population: real subjects carried onto sampled skeletons.
//!
//! With a handful of real subjects the regressors cannot be fitted meaningfully, so each real
//! subject with a complete skeleton spawns virtual subjects. A virtual subject scales the real
//! one rig-relatively: every point `p` maps to `o + A · diag(s) · Aᵀ (p − o)` with the real
//! subject's ACS `(o, A)` and body scales `s = (s_x, s_y, s_z)` (breadth, trunk length,
//! depth) drawn from normal distributions; skeleton, organs, bones and skin move together.
//! Each organ then gets its own residual variability, drawn per ACS axis: a centroid shift
//! and a log-scale about the centroid, with the figures of [`ORGAN_VARIABILITY`] (from the
//! literature in `data/anatomy/VARIABILITY.md`). Virtual subjects name the real subject they come from (`derived_from`).

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use same_schemas::vocab::OrganKey;

use super::Subject;
use crate::ari::decompose::centroid;
use crate::ari::error::AriError;
use crate::body::Acs;

/// Standard deviation of the body scales `(s_x, s_y, s_z)` (breadth, trunk length, depth):
/// stature varies by about 4 % in adults of one sex, trunk depth with BMI by more.
pub const BODY_SCALE_SD: [f64; 3] = [0.05, 0.05, 0.08];

/// Residual variability of one organ beyond the body scales.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrganVariability {
    pub organ: &'static str,
    /// Centroid shift standard deviation per ACS axis, metres.
    pub shift_sd_m: [f64; 3],
    /// Log-scale standard deviation (≈ coefficient of variation of the organ's size).
    pub log_scale_sd: f64,
}

/// Per-organ figures: kidney length 111 ± 12.6 mm (Glodny et al., BMC Urol 2009) and
/// cranio-caudal shift 11.1 mm (SpringerPlus 2014;3:131); liver span 14.0 ± 1.7 cm (Kratzer
/// et al., J Ultrasound Med 2003); spleen length 9.96 ± 2.1 cm (Caglar et al., Folia Morphol
/// 2014). Organs without a figure use [`DEFAULT_VARIABILITY`].
pub const ORGAN_VARIABILITY: [OrganVariability; 4] = [
    OrganVariability {
        organ: "kidney_left",
        shift_sd_m: [0.006, 0.011, 0.006],
        log_scale_sd: 0.11,
    },
    OrganVariability {
        organ: "kidney_right",
        shift_sd_m: [0.006, 0.011, 0.006],
        log_scale_sd: 0.11,
    },
    OrganVariability {
        organ: "liver",
        shift_sd_m: [0.008, 0.012, 0.008],
        log_scale_sd: 0.12,
    },
    OrganVariability {
        organ: "spleen",
        shift_sd_m: [0.008, 0.012, 0.008],
        log_scale_sd: 0.21,
    },
];

/// Variability of organs without a literature figure.
pub const DEFAULT_VARIABILITY: OrganVariability = OrganVariability {
    organ: "",
    shift_sd_m: [0.008, 0.010, 0.008],
    log_scale_sd: 0.10,
};

fn variability(organ: &str) -> OrganVariability {
    ORGAN_VARIABILITY
        .into_iter()
        .find(|v| v.organ == organ)
        .unwrap_or(DEFAULT_VARIABILITY)
}

fn normal(sd: f64) -> Result<Normal<f64>, AriError> {
    Normal::new(0.0, sd).map_err(|e| AriError::Training {
        organ: String::new(),
        message: format!("normal distribution: {e}"),
    })
}

/// How a virtual subject was made from its real one: the body scales about the real ACS and
/// each organ's own centroid scale and shift (ACS axes). It maps points of the virtual
/// subject back into the real subject, so that a real label volume answers what tissue a
/// virtual point is in.
#[derive(Debug, Clone, PartialEq)]
pub struct Warp {
    /// The real subject's ACS.
    pub acs: Acs,
    /// `(s_x, s_y, s_z)`.
    pub body_scale: Vector3<f64>,
    /// Per organ, its own warp after the body's.
    pub organs: BTreeMap<OrganKey, OrganWarp>,
}

/// One organ's variability draw, in the real subject's ACS: `p ↦ c + (p − c) ⊙ scale + shift`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrganWarp {
    /// The carried centroid `c`, metres.
    pub centroid: Point3<f64>,
    pub scale: Vector3<f64>,
    /// Metres.
    pub shift: Vector3<f64>,
}

impl Warp {
    /// Real to virtual, for points that move with the body (bones, skin, keypoints).
    pub fn body(&self, p: &Point3<f64>) -> Point3<f64> {
        self.acs.to_parent(&Point3::from(
            self.acs.to_local(p).coords.component_mul(&self.body_scale),
        ))
    }

    /// Virtual to real, for points that move with the body.
    pub fn body_inverse(&self, p: &Point3<f64>) -> Point3<f64> {
        self.acs.to_parent(&Point3::from(
            self.acs.to_local(p).coords.component_div(&self.body_scale),
        ))
    }

    /// Virtual to real, for points of `organ` (the body inverse for organs without a warp).
    pub fn organ_inverse(&self, organ: OrganKey, p: &Point3<f64>) -> Point3<f64> {
        match self.organs.get(&organ) {
            Some(w) => {
                let local = self.acs.to_local(p);
                let carried = w.centroid + (local - w.shift - w.centroid).component_div(&w.scale);
                self.body_inverse(&self.acs.to_parent(&carried))
            }
            None => self.body_inverse(p),
        }
    }

    /// The BMI of the virtual body relative to the real one: mass scales with
    /// `s_x s_y s_z`, stature with `s_y`, so BMI with `s_x s_z / s_y`.
    pub fn bmi_factor(&self) -> f64 {
        self.body_scale.x * self.body_scale.z / self.body_scale.y
    }
}

/// `count` virtual subjects of `real` (which needs a complete skeleton), seeded by `seed` and
/// the subject's id, named `<id>.v<n>`.
pub fn generate(real: &Subject, count: usize, seed: u64) -> Result<Vec<Subject>, AriError> {
    Ok(generate_warped(real, count, seed)?
        .into_iter()
        .map(|(s, _)| s)
        .collect())
}

/// [`generate`], with the [`Warp`] of each virtual subject.
pub fn generate_warped(
    real: &Subject,
    count: usize,
    seed: u64,
) -> Result<Vec<(Subject, Warp)>, AriError> {
    let skeleton = real.skeleton.complete()?;
    let acs = *skeleton.acs();
    let id_hash = real.id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    let unit = normal(1.0)?;
    (0..count)
        .map(|n| {
            let mut rng = ChaCha8Rng::seed_from_u64(
                seed ^ id_hash ^ (n as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            );
            let s = Vector3::from_fn(|a, _| 1.0 + BODY_SCALE_SD[a] * unit.sample(&mut rng));
            let mut warp = Warp {
                acs,
                body_scale: s,
                organs: BTreeMap::new(),
            };
            let mut organs = BTreeMap::new();
            for (key, surface) in &real.organs {
                let v = variability(key.as_str());
                let carried = surface.map(|p| warp.body(p));
                let c = acs.to_local(&centroid(carried.vertices()));
                let shift = Vector3::from_fn(|a, _| v.shift_sd_m[a] * unit.sample(&mut rng));
                let scale = Vector3::from_fn(|_, _| (v.log_scale_sd * unit.sample(&mut rng)).exp());
                organs.insert(
                    *key,
                    carried.map(|p| {
                        let local = acs.to_local(p);
                        acs.to_parent(&(c + (local - c).component_mul(&scale) + shift))
                    }),
                );
                warp.organs.insert(
                    *key,
                    OrganWarp {
                        centroid: c,
                        scale,
                        shift,
                    },
                );
            }
            let mut skel = real.skeleton;
            for j in crate::ari::skeleton::Joint::ALL {
                if let Some(p) = real.skeleton.get(j) {
                    skel.set(j, warp.body(&p));
                }
            }
            let subject = Subject {
                id: format!("{}.v{n}", real.id),
                derived_from: Some(real.id.clone()),
                organs,
                bones: real
                    .bones
                    .iter()
                    .map(|(k, b)| (k.clone(), b.map(|p| warp.body(p))))
                    .collect(),
                skin: real.skin.as_ref().map(|b| b.map(|p| warp.body(p))),
                imaged: None,
                skeleton: skel,
                notes: vec![format!(
                    "virtual subject of `{}`, body scales {s:?}",
                    real.id
                )],
            };
            Ok((subject, warp))
        })
        .collect()
}
