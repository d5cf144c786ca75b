//! The training recipe of the committed prior, shared by `same train prior`, the ARI
//! evaluation and the asset's regeneration test, so that all three train the same way.
//!
//! * Organs: the paper's 11 ARI structures ([`PAPER_ORGANS`]; its "lung" is both lungs),
//!   kept when at least one subject with a complete skeleton has them.
//! * Bone groups: [`BONE_GROUPS`], kept when the reference subject has them.
//! * Virtual population: [`VIRTUAL_PER_SUBJECT`] per real subject with a complete skeleton,
//!   seed [`POPULATION_SEED`].
//! * Regression: ridge with [`RIDGE_LAMBDA`]. OLS on the near-collinear features of a
//!   two-subject population extrapolates wildly on a body-model rig; a small penalty keeps
//!   the regressors bounded. Pooling by [`pooling`]: within-subject while the cohort has no
//!   more real subjects than `φ` has features, pooled (the paper's) beyond.
//! * Reference: the first subject of the cohort with a complete skeleton (ICRP AM for the
//!   shipped phantoms). An organ the reference lacks has its template placed on the first
//!   real subject with a complete skeleton that has it (the TotalSegmentator example's aorta
//!   and IVC; [`OrganPrior::placed_on`](super::prior::OrganPrior::placed_on)).

use same_schemas::vocab::{LabelSource, OrganKey, organ_for_label};

use super::bones::{BONE_GROUPS, BoneGroup};
use super::cohort::{Subject, virtual_population};
use super::error::AriError;
use super::features::FEATURE_DIM;
use super::prior::TrainConfig;
use super::regress::{Method, Pooling};

/// The seed of the virtual population.
pub const POPULATION_SEED: u64 = 20_240_110;
/// Virtual subjects per real subject.
pub const VIRTUAL_PER_SUBJECT: usize = 24;
/// The ridge penalty (on `‖W‖_F²`, features in metres).
pub const RIDGE_LAMBDA: f64 = 1e-3;

/// The shipped cohort manifest of the committed prior, relative to the repository root (its
/// paths relative to `../shared/data/anatomy`).
pub const SHIPPED_MANIFEST: &str = "edge/src/ari/cohort/shipped.tsv";

/// The provenance lines of the committed prior (`edge/assets/ari_prior_v3.json`): the
/// `--source` lines of its `same train prior` command (`docs/cohort.md`).
pub const COMMITTED_PRIOR_SOURCES: [&str; 3] = [
    "data/anatomy/icrp110 AM, AF (ICRP Publication 110)",
    "data/anatomy/hubmap_vh_male (HuBMAP Visible Human male, CC BY 4.0)",
    "data/anatomy/totalsegmentator_example (TotalSegmentator example CT, Apache-2.0)",
];
/// The pooling of a training set behind which stand `real_subjects` real subjects.
///
/// `G` real subjects are `G` anatomies, however many synthetic copies they have. The
/// between-subject part of a pooled fit is a regression of `G` points on the
/// [`FEATURE_DIM`]-dimensional `φ`: with `G ≤ FEATURE_DIM` it interpolates the differences
/// between those anatomies and extrapolates them to a new skeleton (on the shipped cohort's
/// leave-one-out it placed the pancreas 70 mm off, `docs/results/ari.md`). So up to
/// `FEATURE_DIM` real subjects the slope is learned within subjects only
/// ([`Pooling::WithinSubject`]); beyond, the paper's pooled regression. With a single real
/// subject the two are the same fit, named pooled.
pub fn pooling(real_subjects: usize) -> Pooling {
    if (2..=FEATURE_DIM).contains(&real_subjects) {
        Pooling::WithinSubject
    } else {
        Pooling::Pooled
    }
}

/// The number of distinct real subjects behind `subjects` (a virtual subject counts as the
/// real subject it was made from) that have a complete skeleton.
pub fn real_subjects(subjects: &[Subject]) -> usize {
    let mut ids: Vec<&str> = subjects
        .iter()
        .filter(|s| s.skeleton.complete().is_ok())
        .map(|s| s.real_id())
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids.len()
}
/// The paper's 11 ARI structures, as `paper` labels of `schemas/data/label_map.tsv`.
pub const PAPER_ORGANS: [&str; 11] = [
    "aorta",
    "bladder",
    "heart",
    "left kidney",
    "right kidney",
    "liver",
    "lung",
    "pancreas",
    "spleen",
    "thyroid",
    "inferior vena cava",
];
/// The organs ATI's keypoint baseline is calibrated for.
pub const KEYPOINT_BASELINE_ORGANS: [&str; 3] = ["liver", "kidney_right", "kidney_left"];

/// The organ keys of [`PAPER_ORGANS`], in that order, each once.
pub fn paper_organs() -> Vec<OrganKey> {
    let mut organs: Vec<OrganKey> = Vec::new();
    for label in PAPER_ORGANS {
        for k in organ_for_label(LabelSource::Paper, label) {
            if !organs.contains(&k) {
                organs.push(k);
            }
        }
    }
    organs
}

/// The first subject with a complete skeleton.
pub fn default_reference(subjects: &[Subject]) -> Option<&str> {
    subjects
        .iter()
        .find(|s| s.skeleton.complete().is_ok())
        .map(|s| s.id.as_str())
}

/// The real subjects followed by `per_subject` virtual subjects of each real one with a
/// complete skeleton (the others cannot be carried onto sampled skeletons).
pub fn with_virtual_population(
    real: &[Subject],
    per_subject: usize,
    seed: u64,
) -> Result<Vec<Subject>, AriError> {
    let mut subjects = real.to_vec();
    for s in real {
        if s.skeleton.complete().is_ok() {
            subjects.extend(virtual_population::generate(s, per_subject, seed)?);
        }
    }
    Ok(subjects)
}

/// What [`config`] left out, and why (for the log).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Omitted {
    pub organs: Vec<OrganKey>,
    pub bones: Vec<&'static str>,
}

/// The recipe's [`TrainConfig`] for `subjects` (real and virtual) with `reference`:
/// organs some usable subject has, bone groups the reference has.
pub fn config(
    subjects: &[Subject],
    reference: &str,
    method: Method,
    seed: Option<u64>,
    sources: Vec<String>,
) -> (TrainConfig, Omitted) {
    let usable: Vec<&Subject> = subjects
        .iter()
        .filter(|s| s.skeleton.complete().is_ok())
        .collect();
    let trainable = |k: &OrganKey| usable.iter().any(|s| s.organs.contains_key(k));
    let mut omitted = Omitted::default();
    let organs: Vec<OrganKey> = paper_organs()
        .into_iter()
        .filter(|k| {
            let ok = trainable(k);
            if !ok {
                omitted.organs.push(*k);
            }
            ok
        })
        .collect();
    let reference_subject = usable.iter().find(|s| s.id == reference);
    let bones: Vec<BoneGroup> = BONE_GROUPS
        .iter()
        .filter(|g| {
            let ok = reference_subject.is_some_and(|s| s.bones.contains_key(g.bone));
            if !ok {
                omitted.bones.push(g.bone);
            }
            ok
        })
        .copied()
        .collect();
    let baseline_organs = KEYPOINT_BASELINE_ORGANS
        .iter()
        .filter_map(|k| OrganKey::new(k))
        .filter(|k| trainable(k))
        .collect();
    (
        TrainConfig {
            reference: reference.to_owned(),
            organs,
            method,
            pooling: pooling(real_subjects(subjects)),
            seed,
            sources,
            bones,
            baseline_organs,
        },
        omitted,
    )
}

/// The recipe's regression.
pub fn method() -> Method {
    Method::Ridge {
        lambda: RIDGE_LAMBDA,
    }
}

/// The source line that describes a virtual population.
pub fn population_source(per_subject: usize, seed: u64) -> String {
    format!("virtual population: {per_subject} per real subject, seed {seed}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_few_real_subjects_are_pooled_within_subjects() {
        assert_eq!(pooling(1), Pooling::Pooled);
        assert_eq!(pooling(3), Pooling::WithinSubject);
        assert_eq!(pooling(FEATURE_DIM), Pooling::WithinSubject);
        assert_eq!(pooling(FEATURE_DIM + 1), Pooling::Pooled);
    }

    #[test]
    fn paper_organs_are_the_eleven_structures_with_both_lungs() {
        let keys: Vec<&str> = paper_organs().iter().map(|k| k.as_str()).collect();
        assert_eq!(keys.len(), 12, "{keys:?}");
        for k in [
            "aorta",
            "lung_left",
            "lung_right",
            "inferior_vena_cava",
            "liver",
        ] {
            assert!(keys.contains(&k), "{k} in {keys:?}");
        }
    }
}
