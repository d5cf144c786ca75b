//! Training a prior from a cohort directory (`same train prior`): import, virtual
//! population, [`register`](super::prior::register), [`fit`](super::prior::fit), with the
//! registrations cached.
//!
//! Everything before the fit depends only on the cohort's files, the import parameters,
//! the virtual population and the reference, so its result ([`Registrations`], with what
//! the recipe left out) is cached under a key that hashes exactly those inputs
//! ([`cache_key`]). A retraining after a change of regression (method, penalty) finds it and
//! only fits, which takes seconds. Cached values round-trip exactly (JSON with exact `f64`
//! parsing), so a cached retraining gives the same bytes as a fresh one.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use same_schemas::OrganKey;
use serde::{Deserialize, Serialize};

use super::cohort::{CohortManifest, SubjectSource, rig};
use super::error::AriError;
use super::import::ImportConfig;
use super::prior::{self, PriorAsset, Registrations, TrainConfig};
use super::recipe;
use super::regress::Method;
use crate::body::BodyModel;
use same_schemas::digest::{Sha256Hex, sha256_hex};

/// Bumped whenever registration (import, conditioning skeleton, population, decomposition,
/// dense correspondence) changes, so that older cache entries are not reused. The template
/// library and the body model are keyed by their sha256. Version 2: skeletons from the body
/// model fitted to each skin ([`rig`](super::cohort::rig)), and dense correspondence.
/// Version 3: organs cut off by the field of view left out, skins from a CT, and skeletons
/// fitted to a partial field of view.
pub const REGISTRATION_VERSION: u32 = 3;

/// How to train from a cohort.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// The cohort manifest (see [`CohortManifest`]).
    pub manifest: PathBuf,
    /// The folder the manifest's relative paths start from.
    pub cohort_dir: PathBuf,
    pub import: ImportConfig,
    pub virtual_per_subject: usize,
    pub seed: u64,
    /// The reference subject; by default the first with a complete skeleton.
    pub reference: Option<String>,
    pub method: Method,
    /// Provenance lines of the asset; the virtual population's line is appended.
    pub sources: Vec<String>,
    /// Where registrations are cached; `None` disables the cache.
    pub cache_dir: Option<PathBuf>,
}

impl TrainOptions {
    /// The committed recipe ([`recipe`]: its import, virtual population, seed
    /// and method; the default reference) on the cohort of `manifest`, without sources or a
    /// cache.
    pub fn recipe(manifest: PathBuf, cohort_dir: PathBuf) -> Self {
        TrainOptions {
            manifest,
            cohort_dir,
            import: ImportConfig::default(),
            virtual_per_subject: recipe::VIRTUAL_PER_SUBJECT,
            seed: recipe::POPULATION_SEED,
            reference: None,
            method: recipe::method(),
            sources: Vec::new(),
            cache_dir: None,
        }
    }

    /// The training of the committed prior: [`Self::recipe`] on the shipped cohort
    /// (`manifest`: [`recipe::SHIPPED_MANIFEST`] of the repository) with its provenance
    /// lines ([`recipe::COMMITTED_PRIOR_SOURCES`]).
    pub fn committed_prior(manifest: PathBuf, cohort_dir: PathBuf) -> Self {
        TrainOptions {
            sources: recipe::COMMITTED_PRIOR_SOURCES
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            ..Self::recipe(manifest, cohort_dir)
        }
    }
}

/// A step of [`train_cohort`], for progress reporting.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// The work ahead: subjects to import and structures to register (0 on a cache hit).
    Plan {
        subjects: usize,
        structures: usize,
    },
    Importing(String),
    /// Fitting the body model to a subject's skin (its conditioning skeleton).
    FittingBody(String),
    Population,
    Registering(String),
    CacheHit(PathBuf),
    Fitting,
}

/// The cached result of registration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CachedRegistrations {
    pub key: String,
    pub registrations: Registrations,
    pub real_subjects: Vec<String>,
    /// Real subjects with a complete skeleton (the only ones that enter the prior).
    pub usable_real_subjects: Vec<String>,
    pub virtual_subjects: usize,
    pub omitted_organs: Vec<OrganKey>,
    pub omitted_bones: Vec<String>,
    /// Import notes, one line per subject.
    pub notes: Vec<String>,
}

/// What [`train_cohort`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    pub asset: PriorAsset,
    /// The asset's canonical bytes.
    pub bytes: Vec<u8>,
    pub registration: CachedRegistrations,
    /// The cache file read (`Some` on a hit) or written.
    pub cache_file: Option<PathBuf>,
    pub cache_hit: bool,
    pub timings: Vec<(String, Duration)>,
}

fn err(path: &Path, message: impl Into<String>) -> AriError {
    AriError::Cohort {
        path: path.to_owned(),
        message: message.into(),
    }
}

fn file_digest(path: &Path) -> Result<String, AriError> {
    same_schemas::digest::sha256_file(path).map_err(|e| AriError::io(path, e))
}

/// The cache key of a training's registration: sha256 over [`REGISTRATION_VERSION`], the
/// body model's and the committed template library's sha256, the manifest text, every input
/// file's sha256 (a mesh folder's files by name), the import parameters, the virtual
/// population and the reference.
pub fn cache_key(options: &TrainOptions, manifest: &CohortManifest) -> Result<String, AriError> {
    let mut h = Sha256Hex::new();
    let text = std::fs::read(&options.manifest).map_err(|e| AriError::io(&options.manifest, e))?;
    h.update(format!(
        "v{REGISTRATION_VERSION}\nbody model {}\n",
        BodyModel::committed_sha256()
    ));
    h.update(sha256_hex(super::template::library::TEMPLATES_V1));
    h.update(&text);
    for (id, source) in &manifest.subjects {
        h.update(format!("\n{id}\n"));
        match source {
            SubjectSource::Nifti {
                volume, labels, ct, ..
            } => {
                h.update(file_digest(volume)?);
                h.update(file_digest(labels)?);
                if let Some(ct) = ct {
                    h.update(format!("ct {}", file_digest(ct)?));
                }
            }
            SubjectSource::Meshes { dir } => {
                let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
                    .map_err(|e| AriError::io(dir, e))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.is_file())
                    .collect();
                files.sort();
                for f in files {
                    h.update(
                        f.file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                    );
                    h.update(file_digest(&f)?);
                }
            }
        }
    }
    h.update(format!(
        "\n{:?}\n{} {}\n{:?}\n",
        options.import, options.virtual_per_subject, options.seed, options.reference
    ));
    Ok(h.finish())
}

fn read_cache(path: &Path, key: &str) -> Option<CachedRegistrations> {
    let bytes = std::fs::read(path).ok()?;
    let cached: CachedRegistrations = serde_json::from_slice(&bytes).ok()?;
    (cached.key == key).then_some(cached)
}

fn register(
    options: &TrainOptions,
    manifest: &CohortManifest,
    key: String,
    progress: &mut impl FnMut(Step),
    timings: &mut Vec<(String, Duration)>,
) -> Result<CachedRegistrations, AriError> {
    let structures = recipe::paper_organs().len() + super::bones::BONE_GROUPS.len();
    progress(Step::Plan {
        subjects: manifest.subjects.len(),
        structures,
    });
    let t = Instant::now();
    let mut real = Vec::with_capacity(manifest.subjects.len());
    for (id, source) in &manifest.subjects {
        progress(Step::Importing(id.clone()));
        real.push(
            CohortManifest {
                subjects: vec![(id.clone(), source.clone())],
            }
            .import(&options.import)?
            .remove(0),
        );
    }
    timings.push(("import".into(), t.elapsed()));
    let t = Instant::now();
    let model = BodyModel::committed()
        .map_err(|e| err(&options.manifest, format!("the body model: {e}")))?;
    for subject in &mut real {
        progress(Step::FittingBody(subject.id.clone()));
        rig::condition_on_rig(subject, &model)?;
    }
    timings.push(("body fits (conditioning skeletons)".into(), t.elapsed()));
    progress(Step::Population);
    let t = Instant::now();
    let subjects =
        recipe::with_virtual_population(&real, options.virtual_per_subject, options.seed)?;
    timings.push(("virtual population".into(), t.elapsed()));
    let reference = match &options.reference {
        Some(r) => r.clone(),
        None => recipe::default_reference(&real)
            .ok_or_else(|| err(&options.manifest, "no subject has a complete skeleton"))?
            .to_owned(),
    };
    let (config, omitted) = recipe::config(&subjects, &reference, options.method, None, Vec::new());
    let t = Instant::now();
    let registrations = prior::register(&subjects, &config, |name| {
        progress(Step::Registering(name.to_owned()))
    })?;
    timings.push(("registration".into(), t.elapsed()));
    Ok(CachedRegistrations {
        key,
        registrations,
        real_subjects: real.iter().map(|s| s.id.clone()).collect(),
        usable_real_subjects: real
            .iter()
            .filter(|s| s.skeleton.complete().is_ok())
            .map(|s| s.id.clone())
            .collect(),
        virtual_subjects: subjects.len() - real.len(),
        omitted_organs: omitted.organs,
        omitted_bones: omitted.bones.iter().map(|b| (*b).to_owned()).collect(),
        notes: real
            .iter()
            .map(|s| {
                format!(
                    "{}: {} organs, {} bones, skin {}, missing joints {:?}; {}",
                    s.id,
                    s.organs.len(),
                    s.bones.len(),
                    if s.skin.is_some() { "yes" } else { "no" },
                    s.skeleton
                        .missing()
                        .iter()
                        .map(|j| j.as_str())
                        .collect::<Vec<_>>(),
                    s.notes.join("; ")
                )
            })
            .collect(),
    })
}

/// Trains a prior from a cohort with the committed recipe ([`recipe`]), reusing cached
/// registrations when the inputs are unchanged.
pub fn train_cohort(
    options: &TrainOptions,
    mut progress: impl FnMut(Step),
) -> Result<Trained, AriError> {
    let mut timings = Vec::new();
    let t = Instant::now();
    let manifest = CohortManifest::read_file(&options.manifest, &options.cohort_dir)?;
    let key = cache_key(options, &manifest)?;
    timings.push(("hashing the inputs".into(), t.elapsed()));
    let cache_file = options
        .cache_dir
        .as_ref()
        .map(|d| d.join(format!("registrations-{key}.json")));
    let cached = cache_file.as_deref().and_then(|f| read_cache(f, &key));
    let cache_hit = cached.is_some();
    let registration = match cached {
        Some(c) => {
            if let Some(f) = &cache_file {
                progress(Step::CacheHit(f.clone()));
            }
            c
        }
        None => {
            let r = register(options, &manifest, key, &mut progress, &mut timings)?;
            if let (Some(dir), Some(file)) = (&options.cache_dir, &cache_file) {
                std::fs::create_dir_all(dir).map_err(|e| AriError::io(dir, e))?;
                let bytes = serde_json::to_vec(&r).map_err(|e| AriError::Asset(e.to_string()))?;
                std::fs::write(file, bytes).map_err(|e| AriError::io(file, e))?;
            }
            r
        }
    };
    progress(Step::Fitting);
    let t = Instant::now();
    let mut sources = options.sources.clone();
    sources.push(recipe::population_source(
        options.virtual_per_subject,
        options.seed,
    ));
    let config = TrainConfig {
        reference: registration.registrations.reference.clone(),
        organs: registration
            .registrations
            .organs
            .iter()
            .map(|o| o.organ)
            .collect(),
        method: options.method,
        pooling: recipe::pooling(registration.usable_real_subjects.len()),
        seed: Some(options.seed),
        sources,
        bones: Vec::new(),
        baseline_organs: Vec::new(),
    };
    let asset = prior::fit(&registration.registrations, &config)?;
    let bytes = asset.to_bytes()?;
    timings.push(("fit".into(), t.elapsed()));
    Ok(Trained {
        asset,
        bytes,
        registration,
        cache_file,
        cache_hit,
        timings,
    })
}
