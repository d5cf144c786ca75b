//! The semantic prior database: units `u = (s, d, o, a, b)` distilled from the public sources
//! of `shared/data/semantic` and a cited curated table, with a deterministic, compressed,
//! versioned file format and a build manifest.
//!
//! ```text
//! build(shared/data/semantic, options) -> (Database, BuildStats)
//! write_with_manifest(db, stats, inputs, cloud/assets/semantic_db_v1.jsonl.zst)
//! Database::load(cloud/assets/semantic_db_v1.jsonl.zst)
//! ```

mod anatomy;
mod inputs;
mod manifest;
pub mod sources;
mod stats;
mod store;
mod unit;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

pub use anatomy::{AnatomyResolver, Placement};
pub use inputs::Inputs;
pub use manifest::{MANIFEST_SUFFIX, Manifest, write_with_manifest};
pub use stats::{BuildStats, Counts, SourceStats};
pub use store::{Database, FORMAT, FORMAT_VERSION, FileDigest, StoreError};
pub use unit::{Basis, SourceId, Unit, UnitError};

use crate::ontology::{Ontology, OntologyError};

/// The committed database, relative to the `cloud/` crate.
pub const DEFAULT_DB_PATH: &str = "assets/semantic_db_v1.jsonl.zst";
/// How many validation failures the statistics list.
const MAX_LISTED_REJECTIONS: usize = 20;

/// An error that stops a build.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{file} line {line}: {reason}")]
    Parse {
        file: String,
        line: usize,
        reason: String,
    },
    #[error(transparent)]
    Ontology(#[from] OntologyError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("two different units share the id {0}")]
    IdCollision(String),
}

impl BuildError {
    fn parse(file: &str, line: usize, reason: impl Into<String>) -> Self {
        Self::Parse {
            file: file.to_owned(),
            line,
            reason: reason.into(),
        }
    }
}

/// What to build from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuildOptions {
    /// The sources to import, in any order; duplicates are resolved in [`SourceId::ALL`]
    /// order.
    pub sources: BTreeSet<SourceId>,
}

impl Default for BuildOptions {
    /// Every source, the curated table included.
    fn default() -> Self {
        Self {
            sources: SourceId::ALL.into_iter().collect(),
        }
    }
}

impl BuildOptions {
    /// Includes or excludes the curated table.
    pub fn with_curated(mut self, include: bool) -> Self {
        if include {
            self.sources.insert(SourceId::Curated);
        } else {
            self.sources.remove(&SourceId::Curated);
        }
        self
    }
}

/// A built database with its statistics and the digests of the files it was built from.
#[derive(Debug)]
pub struct Built {
    pub database: Database,
    pub stats: BuildStats,
    /// Source files read, by path relative to the semantic folder.
    pub inputs: BTreeMap<String, FileDigest>,
}

/// Builds the database from `semantic_dir` (`shared/data/semantic`).
pub fn build(semantic_dir: &Path, options: &BuildOptions) -> Result<Built, BuildError> {
    let ontology = Ontology::load()?;
    let mut inputs = Inputs::new(semantic_dir);
    let mut batches: Vec<(SourceId, Vec<Unit>)> = Vec::new();
    let wants = |s: SourceId| options.sources.contains(&s);
    if wants(SourceId::Curated) {
        batches.push((SourceId::Curated, sources::curated::units()?));
    }
    if wants(SourceId::DiseaseOntology) || wants(SourceId::Hsdn) {
        let anatomy = AnatomyResolver::load(&mut inputs, &ontology)?;
        let disease_ontology =
            sources::disease_ontology::DiseaseOntology::load(&mut inputs, &anatomy, &ontology)?;
        if wants(SourceId::DiseaseOntology) {
            batches.push((SourceId::DiseaseOntology, disease_ontology.units()));
        }
        if wants(SourceId::Hsdn) {
            batches.push((
                SourceId::Hsdn,
                sources::hsdn::units(&mut inputs, &disease_ontology)?,
            ));
        }
    }
    if wants(SourceId::Icd10cm) {
        batches.push((
            SourceId::Icd10cm,
            sources::icd10cm::units(&mut inputs, &ontology)?,
        ));
    }
    if wants(SourceId::SymptomOntology) {
        let units = sources::symptom_ontology::units(&mut inputs, &ontology)?;
        batches.push((SourceId::SymptomOntology, units));
    }
    if wants(SourceId::Hpo) {
        batches.push((SourceId::Hpo, sources::hpo::units(&mut inputs, &ontology)?));
    }
    let (database, stats) = assemble(&ontology, batches)?;
    Ok(Built {
        database,
        stats,
        inputs: inputs.digests(),
    })
}

/// Validates, deduplicates and counts the units of each source, in precedence order.
fn assemble(
    ontology: &Ontology,
    mut batches: Vec<(SourceId, Vec<Unit>)>,
) -> Result<(Database, BuildStats), BuildError> {
    batches.sort_by_key(|(s, _)| *s);
    let mut stats = BuildStats::default();
    let mut kept: BTreeMap<(String, String, same_schemas::vocab::OrganKey), Unit> = BTreeMap::new();
    for (source, units) in batches {
        let entry = stats.per_source.entry(source).or_default();
        entry.emitted = units.len();
        for unit in units {
            if let Err(e) = unit.validate(ontology.locations()) {
                entry.rejected += 1;
                if stats.rejections.len() < MAX_LISTED_REJECTIONS {
                    stats.rejections.push(e.to_string());
                }
                continue;
            }
            match kept.entry(unit.dedup_key()) {
                std::collections::btree_map::Entry::Occupied(mut o) => {
                    entry.duplicates += 1;
                    if o.get().basis.source == source {
                        o.get_mut().merge_locations(&unit.locations);
                    }
                }
                std::collections::btree_map::Entry::Vacant(v) => {
                    v.insert(unit);
                }
            }
        }
    }
    let units: Vec<Unit> = kept.into_values().collect();
    let mut ids = BTreeSet::new();
    if let Some(dup) = units.iter().find(|u| !ids.insert(u.id.as_str())) {
        return Err(BuildError::IdCollision(dup.id.clone()));
    }
    for source in stats.per_source.keys().copied().collect::<Vec<_>>() {
        let of_source: Vec<Unit> = units
            .iter()
            .filter(|u| u.basis.source == source)
            .cloned()
            .collect();
        stats.per_source.entry(source).or_default().kept = of_source.len();
        stats
            .per_source_counts
            .insert(source, Counts::of(&of_source));
    }
    for u in &units {
        *stats
            .per_organ
            .entry(u.organ.as_str().to_owned())
            .or_default() += 1;
    }
    stats.totals = Counts::of(&units);
    Ok((Database::new(units), stats))
}
