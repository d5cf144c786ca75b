//! The evaluation cohorts and their priors: the real ICRP phantoms (leave-one-out) and a
//! held-out split of their virtual population (synthetic).

use std::path::Path;
use std::time::{Duration, Instant};

use same_schemas::OrganKey;

use crate::ari::Prior;
use crate::ari::bones::BONE_GROUPS;
pub use crate::ari::cohort::virtual_population::Warp;
use crate::ari::cohort::virtual_population::generate_warped;
use crate::ari::cohort::{Subject, rig};
use crate::ari::import::labels::{LabelTable, TableKind};
use crate::ari::import::{self, ImportConfig, nifti};
use crate::ari::prior::{self, TrainConfig};
use crate::ari::recipe;
use crate::ari::regress::Method;
use crate::body::BodyModel;
use same_schemas::digest::sha256_hex;

use super::phantom::Phantom;
use super::{EVAL_ORGANS, EvalError, EvalSubject, Protocol, TrialRecord, evaluate_subject};

/// By default virtual subjects `v0..v15` of each real one train the virtual-split prior;
/// the rest are held out.
pub const VIRTUAL_TRAINING: usize = 16;
/// Reference BMI of the real phantoms, kg/m² (ICRP reference male 73 kg, 1.76 m; female
/// 60 kg, 1.63 m; ICRP Publication 89 via Publication 110).
pub fn reference_bmi(subject: &str) -> Option<f64> {
    match subject {
        "icrp_am" => Some(73.0 / (1.76 * 1.76)),
        "icrp_af" => Some(60.0 / (1.63 * 1.63)),
        _ => None,
    }
}

/// A real subject and its labelled phantom.
#[derive(Debug, Clone)]
pub struct RealSubject {
    pub subject: Subject,
    pub phantom: Phantom,
}

/// Imports a real subject from a NIfTI label map (the ARI recipe) and keeps its labels
/// (resampled to the import's voxel size) as the phantom.
pub fn load_nifti(
    id: &str,
    volume: &Path,
    labels: &Path,
    kind: TableKind,
) -> Result<RealSubject, EvalError> {
    let config = ImportConfig::default();
    let table = LabelTable::read(labels, kind)?;
    let raw = nifti::read_labels(volume)?;
    let subject = conditioned(import::volume_subject(id, &raw, &table, &config)?)?;
    let phantom =
        Phantom::new(raw.resample_isotropic(config.voxel_m), &table).ok_or_else(|| {
            EvalError::Subject {
                subject: id.to_owned(),
                message: "singular voxel affine".into(),
            }
        })?;
    Ok(RealSubject { subject, phantom })
}

/// A real subject from a folder of organ meshes (the HuBMAP library), with its conditioning
/// skeleton: a training-only subject of the evaluations (no labelled volume to score on).
pub fn load_meshes(id: &str, dir: &Path) -> Result<Subject, EvalError> {
    conditioned(import::mesh_subject(id, dir)?)
}

/// `subject` with its conditioning skeleton ([`rig::condition_on_rig`], the committed body
/// model).
fn conditioned(mut subject: Subject) -> Result<Subject, EvalError> {
    let model = BodyModel::committed().map_err(|e| EvalError::Subject {
        subject: subject.id.clone(),
        message: format!("the body model: {e}"),
    })?;
    rig::condition_on_rig(&mut subject, &model)?;
    Ok(subject)
}

/// A real subject from a segmentation that labels organs only and the CT it segments (the
/// TotalSegmentator example), its skin taken from the CT ([`import::segmented_ct_subject`]) and its
/// conditioning skeleton fitted to that partial field of view: a training-only subject of
/// the evaluations. Its skeleton outside the field of view (above T11 for the example) is
/// extrapolated by the body model, so scoring on it would measure the body fit, not the
/// prior; and a partial skin is no body for probe contacts.
pub fn load_segmented_ct(
    id: &str,
    volume: &Path,
    labels: &Path,
    kind: TableKind,
    ct: &Path,
) -> Result<Subject, EvalError> {
    let config = ImportConfig::default();
    conditioned(import::segmented_ct_subject(
        id, volume, labels, kind, ct, &config,
    )?)
}

/// The ICRP AM and AF phantoms of `data/anatomy/icrp110`.
pub fn load_icrp(dir: &Path) -> Result<Vec<RealSubject>, EvalError> {
    ["AM", "AF"]
        .iter()
        .map(|p| {
            load_nifti(
                &format!("icrp_{}", p.to_lowercase()),
                &dir.join(format!("{p}.nii.gz")),
                &dir.join("labels.tsv"),
                TableKind::Icrp,
            )
        })
        .collect()
}

/// The training sets of both evaluations' splits: the scored real subjects, each with its
/// virtual subjects (and their warps, for the warped phantoms), and the training-only
/// subjects, which with all their virtual subjects train every split.
#[derive(Debug)]
pub struct Splits<'r> {
    pub reals: Vec<&'r RealSubject>,
    /// `populations[i]`: the virtual subjects of `reals[i]`, with their warps.
    pub populations: Vec<Vec<(Subject, Warp)>>,
    /// The training-only subjects with a complete skeleton, each followed by its virtual
    /// subjects ([`recipe::with_virtual_population`] of each).
    pub always: Vec<Subject>,
}

impl<'r> Splits<'r> {
    /// `per_subject` virtual subjects of each subject, seed `seed`; training-only subjects
    /// without a complete skeleton are left out, with a line in `skipped`.
    pub fn new(
        reals: Vec<&'r RealSubject>,
        training_only: &[Subject],
        per_subject: usize,
        seed: u64,
        skipped: &mut Vec<String>,
    ) -> Result<Self, EvalError> {
        let populations = reals
            .iter()
            .map(|r| generate_warped(&r.subject, per_subject, seed))
            .collect::<Result<_, _>>()?;
        let mut always = Vec::new();
        for s in training_only {
            if s.skeleton.complete().is_err() {
                skipped.push(format!("{}: no complete skeleton, not trained on", s.id));
                continue;
            }
            always.extend(recipe::with_virtual_population(
                std::slice::from_ref(s),
                per_subject,
                seed,
            )?);
        }
        Ok(Splits {
            reals,
            populations,
            always,
        })
    }

    /// The training set without `reals[held]`: every other real subject with all its virtual
    /// subjects, then the training-only ones.
    pub fn leave_one_out(&self, held: usize) -> Vec<Subject> {
        let mut training = Vec::new();
        for (j, (r, population)) in self.reals.iter().zip(&self.populations).enumerate() {
            if j != held {
                training.push(r.subject.clone());
                training.extend(population.iter().map(|(s, _)| s.clone()));
            }
        }
        training.extend(self.always.iter().cloned());
        training
    }

    /// The virtual split's training set: every real subject with its first `per_subject`
    /// virtual subjects, then the training-only ones.
    pub fn virtual_split(&self, per_subject: usize) -> Vec<Subject> {
        let mut training: Vec<Subject> = self.reals.iter().map(|r| r.subject.clone()).collect();
        for p in &self.populations {
            training.extend(p.iter().take(per_subject).map(|(s, _)| s.clone()));
        }
        training.extend(self.always.iter().cloned());
        training
    }

    /// The scored real subjects and the training-only ones.
    pub fn real_subjects(&self) -> impl Iterator<Item = &Subject> {
        self.reals
            .iter()
            .map(|r| &r.subject)
            .chain(self.always.iter().filter(|s| !s.is_synthetic()))
    }
}

/// A prior trained for one evaluation split.
#[derive(Debug)]
pub struct SplitPrior {
    pub label: String,
    pub prior: Prior,
    pub sha256: String,
    pub training_subjects: usize,
    pub train_time: Duration,
}

fn train_split(
    label: String,
    subjects: &[Subject],
    reference: &str,
) -> Result<SplitPrior, EvalError> {
    let organs: Vec<OrganKey> = EVAL_ORGANS
        .iter()
        .filter_map(|k| OrganKey::new(k))
        .collect();
    let config = TrainConfig {
        reference: reference.to_owned(),
        organs: organs.clone(),
        method: Method::Ridge {
            lambda: recipe::RIDGE_LAMBDA,
        },
        pooling: recipe::pooling(recipe::real_subjects(subjects)),
        seed: Some(recipe::POPULATION_SEED),
        sources: vec![format!("ATI evaluation split: {label}")],
        bones: BONE_GROUPS.to_vec(),
        baseline_organs: organs,
    };
    let t = Instant::now();
    let asset = prior::train(subjects, &config)?;
    let bytes = asset.to_bytes()?;
    Ok(SplitPrior {
        label,
        sha256: sha256_hex(&bytes),
        prior: Prior::from_bytes(&bytes)?,
        training_subjects: subjects.len(),
        train_time: t.elapsed(),
    })
}

/// Everything one evaluation run produced.
#[derive(Debug)]
pub struct EvalRun {
    pub records: Vec<TrialRecord>,
    pub priors: Vec<(String, String, usize, Duration)>,
    /// Stage timings (label, duration).
    pub timings: Vec<(String, Duration)>,
    /// Subjects that could not be evaluated, and why.
    pub skipped: Vec<String>,
}

/// Runs the protocol: each real subject with a leave-one-out prior, then the held-out
/// virtual subjects with the virtual-split prior. `reals` need complete skeletons;
/// `training_only` (real subjects without a phantom, such as the HuBMAP male) and all their
/// virtual subjects train every prior but are not scored.
pub fn run(
    reals: &[RealSubject],
    training_only: &[Subject],
    protocol: &Protocol,
    mut progress: impl FnMut(&str),
) -> Result<EvalRun, EvalError> {
    let mut run = EvalRun {
        records: Vec::new(),
        priors: Vec::new(),
        timings: Vec::new(),
        skipped: Vec::new(),
    };
    let t = Instant::now();
    let splits = Splits::new(
        reals.iter().collect(),
        training_only,
        protocol.virtual_per_subject,
        recipe::POPULATION_SEED,
        &mut run.skipped,
    )?;
    run.timings.push(("virtual population".into(), t.elapsed()));

    let keep_priors = |p: &SplitPrior, run: &mut EvalRun| {
        run.priors.push((
            p.label.clone(),
            p.sha256.clone(),
            p.training_subjects,
            p.train_time,
        ));
    };
    // (a) Leave one real subject out (with its virtual subjects).
    for (i, held) in reals.iter().enumerate() {
        let training = splits.leave_one_out(i);
        let Some(reference) = training.first().map(|s| s.id.clone()) else {
            run.skipped.push(format!(
                "{}: no other real subject to train on",
                held.subject.id
            ));
            continue;
        };
        progress(&format!("training without {}", held.subject.id));
        let prior = train_split(
            format!("leave-one-out without {}", held.subject.id),
            &training,
            &reference,
        )?;
        keep_priors(&prior, &mut run);
        progress(&format!("trials of {}", held.subject.id));
        let t = Instant::now();
        match EvalSubject::new(
            &held.subject,
            held.phantom.clone(),
            reference_bmi(&held.subject.id),
        ) {
            Ok(s) => run.records.extend(evaluate_subject(
                &prior.prior,
                &s,
                protocol,
                protocol.trials_real,
            )?),
            Err(e) => run.skipped.push(e.to_string()),
        }
        run.timings
            .push((format!("trials of {}", held.subject.id), t.elapsed()));
    }
    // (b) The virtual split.
    let training = splits.virtual_split(protocol.virtual_training);
    if let Some(reference) = training.first().map(|s| s.id.clone()) {
        progress("training the virtual split");
        let prior = train_split("virtual split".into(), &training, &reference)?;
        keep_priors(&prior, &mut run);
        let t = Instant::now();
        for (r, population) in splits.reals.iter().zip(&splits.populations) {
            for (s, warp) in population.iter().skip(protocol.virtual_training) {
                progress(&format!("trials of {}", s.id));
                let bmi = reference_bmi(&r.subject.id).map(|b| b * warp.bmi_factor());
                match EvalSubject::new(s, r.phantom.warped(warp.clone()), bmi) {
                    Ok(e) => run.records.extend(evaluate_subject(
                        &prior.prior,
                        &e,
                        protocol,
                        protocol.trials_virtual,
                    )?),
                    Err(e) => run.skipped.push(e.to_string()),
                }
            }
        }
        run.timings.push((
            "trials of the held-out virtual subjects".into(),
            t.elapsed(),
        ));
    }
    Ok(run)
}
