//! `same eval ari`: the paper's ARI evaluation (Results, the ARI table and Supplementary
//! Table "Organ-wise ARI results") on subjects whose internal anatomy is known.
//!
//! # Protocol (fixed before any result was seen)
//! * **Subjects.** The real subjects with a labelled volume, a complete skeleton and a skin
//!   are scored (the ICRP AM and AF phantoms of the shipped data). Training-only subjects
//!   (the HuBMAP male: meshes, no labelled volume; the TotalSegmentator example: a partial
//!   field of view) train every fold and are never scored.
//! * **(a) Leave one real subject out.** For each real subject `h`, a prior is trained with
//!   the committed recipe ([`crate::ari::recipe`]) on every other real subject and its
//!   virtual subjects; neither `h` nor any virtual subject made from it is trained on, and
//!   the reference (every template) is another real subject. `h` is scored on each organ of
//!   that prior that at least 2 real subjects have.
//! * **(b) Held-out virtual split (synthetic).** A prior trained on every real subject and
//!   the first [`Protocol::virtual_training`] virtual subjects of each scores the other
//!   virtual subjects, with the [generator oracle](baselines::oracle) as the floor.
//! * **Input.** Each method sees the subject's conditioning skeleton (the rig of the body
//!   model fitted to its skin, [`crate::ari::cohort::rig`], as at run time) and its skin; no
//!   further noise.
//! * **Methods.** SAMe and the four baselines of [`baselines`]; each fold fits them on the
//!   samples its prior keeps, with the recipe's ridge penalty and pooling
//!   ([`recipe::pooling`]). When that pooling is not the paper's pooled regression, SAMe is
//!   also scored refitted pooled ([`Method::SamePooled`], an ablation).
//! * **Metrics.** [`metrics`]: centroid error, per-axis error, scale error, support IoU per
//!   case-organ pair, averaged with equal weight per pair; liver target-in-organ inclusion
//!   at [`Protocol::inclusion_tolerance_m`] over the liver's targets (centroid and its 3
//!   landmarks) of every subject.

pub mod baselines;
pub mod metrics;
pub mod report;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use same_schemas::OrganKey;

use self::baselines::{Baselines, Method, Observation, Prediction, oracle};
use self::metrics::{OrganScore, TrueOrgan};
use crate::ari::Prior;
use crate::ari::cohort::Subject;
use crate::ari::cohort::virtual_population::Warp;
use crate::ari::prior::{self, TrainConfig};
use crate::ari::recipe;
use crate::ari::regress::Pooling;
use crate::ati::eval::EvalError;
use crate::ati::eval::cohort::{RealSubject, Splits};
use crate::ati::eval::phantom::Phantom;
use same_schemas::digest::sha256_hex;

/// The organ of the inclusion criterion (the paper's).
pub const INCLUSION_ORGAN: &str = "liver";

/// The evaluation's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Virtual subjects per real subject.
    pub virtual_per_subject: usize,
    /// The first this many virtual subjects of each real one train the virtual-split prior;
    /// the rest are held out.
    pub virtual_training: usize,
    pub seed: u64,
    /// The ridge penalty of the prior and the regression baselines.
    pub lambda: f64,
    /// Metres.
    pub inclusion_tolerance_m: f64,
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol {
            virtual_per_subject: recipe::VIRTUAL_PER_SUBJECT,
            virtual_training: 16,
            seed: recipe::POPULATION_SEED,
            lambda: recipe::RIDGE_LAMBDA,
            inclusion_tolerance_m: 0.010,
        }
    }
}

/// Which part of the protocol a record belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Split {
    /// (a): a real subject, left out.
    LeaveOneOut,
    /// (b): a held-out virtual subject (synthetic).
    VirtualHeldOut,
}

/// One case-organ pair scored for one method.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganRecord {
    pub split: Split,
    pub subject: String,
    pub synthetic: bool,
    pub organ: OrganKey,
    pub method: Method,
    pub score: OrganScore,
    /// Liver only: targets inside the organ or within the tolerance, of `targets`.
    pub included: usize,
    pub targets: usize,
}

/// A prior trained for one fold.
#[derive(Debug, Clone, PartialEq)]
pub struct FoldPrior {
    pub label: String,
    pub sha256: String,
    pub reference: String,
    pub training_subjects: usize,
    pub train_time: Duration,
}

/// Everything one evaluation run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct AriEvalRun {
    pub protocol: Protocol,
    pub records: Vec<OrganRecord>,
    pub priors: Vec<FoldPrior>,
    /// Stage timings (label, duration).
    pub timings: Vec<(String, Duration)>,
    /// What could not be evaluated, and why.
    pub skipped: Vec<String>,
}

/// A trained fold: the prior and the baselines on the same samples.
struct Fold {
    prior: Prior,
    /// The prior refitted with the paper's pooled regression, when the recipe's pooling is
    /// another ([`Method::SamePooled`]).
    pooled: Option<Prior>,
    baselines: Baselines,
}

fn train_fold(
    label: String,
    training: &[Subject],
    protocol: &Protocol,
    run: &mut AriEvalRun,
) -> Result<Option<Fold>, EvalError> {
    let Some(reference) = recipe::default_reference(training).map(str::to_owned) else {
        run.skipped.push(format!(
            "{label}: no training subject with a complete skeleton"
        ));
        return Ok(None);
    };
    let t = Instant::now();
    let (config, _) = recipe::config(
        training,
        &reference,
        crate::ari::regress::Method::Ridge {
            lambda: protocol.lambda,
        },
        Some(protocol.seed),
        vec![format!("ARI evaluation: {label}")],
    );
    let registrations = prior::register(training, &config, |_| {})?;
    let bytes = prior::fit(&registrations, &config)?.to_bytes()?;
    let prior = Prior::from_bytes(&bytes)?;
    let train_time = t.elapsed();
    let pooled = if config.pooling == Pooling::Pooled {
        None
    } else {
        let pooled = TrainConfig {
            pooling: Pooling::Pooled,
            ..config.clone()
        };
        Some(Prior::from_bytes(
            &prior::fit(&registrations, &pooled)?.to_bytes()?,
        )?)
    };
    let by_id: BTreeMap<&str, &Subject> = training.iter().map(|s| (s.id.as_str(), s)).collect();
    let mut observations = BTreeMap::new();
    for s in training {
        if let Ok(o) = Observation::of(s) {
            observations.insert(s.id.as_str(), o);
        }
    }
    let baselines = Baselines::fit(
        &registrations,
        &by_id,
        &observations,
        protocol.lambda,
        config.pooling,
    )?;
    run.priors.push(FoldPrior {
        label,
        sha256: sha256_hex(&bytes),
        reference,
        training_subjects: training.len(),
        train_time,
    });
    Ok(Some(Fold {
        prior,
        pooled,
        baselines,
    }))
}

/// Scores `prediction` of `organ` against `subject` (and its phantom, for inclusion).
#[allow(clippy::too_many_arguments)]
fn record(
    split: Split,
    subject: &Subject,
    truth: &TrueOrgan,
    obs: &Observation,
    phantom: &Phantom,
    organ: OrganKey,
    method: Method,
    prediction: &Prediction,
    protocol: &Protocol,
) -> Option<OrganRecord> {
    let score = truth.score(
        &prediction.centroid,
        prediction.vertices.iter().copied(),
        obs.skeleton.acs(),
    )?;
    let (included, targets) = if organ.as_str() == INCLUSION_ORGAN {
        let hits = prediction
            .targets
            .iter()
            .filter(|p| truth.includes(phantom, organ, p, protocol.inclusion_tolerance_m))
            .count();
        (hits, prediction.targets.len())
    } else {
        (0, 0)
    };
    Some(OrganRecord {
        split,
        subject: subject.id.clone(),
        synthetic: subject.is_synthetic(),
        organ,
        method,
        score,
        included,
        targets,
    })
}

/// Scores every method on `subject` for `organs` of `fold`; with `generator`, the oracle too.
#[allow(clippy::too_many_arguments)]
fn evaluate_subject(
    split: Split,
    fold: &Fold,
    subject: &Subject,
    phantom: &Phantom,
    organs: &[OrganKey],
    generator: Option<(&Subject, &Warp)>,
    protocol: &Protocol,
    run: &mut AriEvalRun,
) -> Result<(), EvalError> {
    let obs = match Observation::of(subject) {
        Ok(o) => o,
        Err(e) => {
            run.skipped.push(format!("{}: {e}", subject.id));
            return Ok(());
        }
    };
    let acs = *obs.skeleton.acs();
    for &organ in organs {
        let Some(truth) = subject
            .organs
            .get(&organ)
            .and_then(|s| TrueOrgan::new(s.vertices().to_vec(), &acs))
        else {
            continue;
        };
        let mut predictions = Vec::new();
        for method in Method::COMPARED {
            if let Some(p) = fold.baselines.predict(&fold.prior, method, organ, &obs)? {
                predictions.push((method, p));
            }
        }
        if let Some(pooled) = &fold.pooled {
            if let Some(p) = fold.baselines.predict(pooled, Method::Same, organ, &obs)? {
                predictions.push((Method::SamePooled, p));
            }
        }
        if let Some((real, warp)) = generator {
            if let Some(p) = oracle(real, warp, organ, &obs.skeleton) {
                predictions.push((Method::Oracle, p));
            }
        }
        for (method, p) in &predictions {
            if let Some(r) = record(
                split, subject, &truth, &obs, phantom, organ, *method, p, protocol,
            ) {
                run.records.push(r);
            }
        }
    }
    Ok(())
}

/// Runs the protocol on `reals` (each with its phantom, scored); `training_only` are real
/// subjects (the HuBMAP male, the TotalSegmentator example) that, with their virtual
/// subjects, train every prior but are not scored. `progress` is told each step.
pub fn run(
    reals: &[RealSubject],
    training_only: &[Subject],
    protocol: &Protocol,
    mut progress: impl FnMut(&str),
) -> Result<AriEvalRun, EvalError> {
    let mut run = AriEvalRun {
        protocol: *protocol,
        records: Vec::new(),
        priors: Vec::new(),
        timings: Vec::new(),
        skipped: Vec::new(),
    };
    let usable: Vec<&RealSubject> = reals
        .iter()
        .filter(|r| {
            let ok = r.subject.skeleton.complete().is_ok();
            if !ok {
                run.skipped.push(format!(
                    "{}: no complete skeleton (missing {:?})",
                    r.subject.id,
                    r.subject.skeleton.missing()
                ));
            }
            ok
        })
        .collect();
    progress("virtual population");
    let t = Instant::now();
    let splits = Splits::new(
        usable,
        training_only,
        protocol.virtual_per_subject,
        protocol.seed,
        &mut run.skipped,
    )?;
    run.timings.push(("virtual population".into(), t.elapsed()));

    // (a) Leave one real subject out, with its virtual subjects.
    let t = Instant::now();
    for (i, held) in splits.reals.iter().enumerate() {
        let training = splits.leave_one_out(i);
        progress(&format!(
            "leave-one-out: training without {}",
            held.subject.id
        ));
        let label = format!("leave-one-out without {}", held.subject.id);
        let Some(fold) = train_fold(label, &training, protocol, &mut run)? else {
            continue;
        };
        let organs: Vec<OrganKey> = fold
            .prior
            .organs()
            .filter(|k| {
                splits
                    .real_subjects()
                    .filter(|s| s.organs.contains_key(k))
                    .count()
                    >= 2
            })
            .collect();
        evaluate_subject(
            Split::LeaveOneOut,
            &fold,
            &held.subject,
            &held.phantom,
            &organs,
            None,
            protocol,
            &mut run,
        )?;
    }
    run.timings
        .push(("leave-one-out folds".into(), t.elapsed()));

    // (b) The held-out virtual split.
    let t = Instant::now();
    let training = splits.virtual_split(protocol.virtual_training);
    progress("virtual split: training");
    if let Some(fold) = train_fold("virtual split".into(), &training, protocol, &mut run)? {
        let organs: Vec<OrganKey> = fold.prior.organs().collect();
        for (real, population) in splits.reals.iter().zip(&splits.populations) {
            for (s, warp) in population.iter().skip(protocol.virtual_training) {
                progress(&format!("virtual split: {}", s.id));
                let phantom = real.phantom.warped(warp.clone());
                evaluate_subject(
                    Split::VirtualHeldOut,
                    &fold,
                    s,
                    &phantom,
                    &organs,
                    Some((&real.subject, warp)),
                    protocol,
                    &mut run,
                )?;
            }
        }
    }
    run.timings.push(("virtual split".into(), t.elapsed()));
    Ok(run)
}
