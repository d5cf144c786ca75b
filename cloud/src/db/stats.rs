//! Build statistics: what each source gave and what the database holds.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use super::unit::{SourceId, Unit};
use crate::ontology::text::canonical;

/// What one source contributed.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceStats {
    /// Units the importer produced.
    pub emitted: usize,
    /// Units that failed validation.
    pub rejected: usize,
    /// Units dropped as duplicates of a unit kept from this or an earlier source.
    pub duplicates: usize,
    /// Units in the database.
    pub kept: usize,
}

/// Counts over a database.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    pub units: usize,
    pub organs: usize,
    /// Distinct `organ:location` pairs, `organ:whole` included.
    pub locations: usize,
    pub unique_symptoms: usize,
    pub unique_diagnoses: usize,
}

impl Counts {
    /// The counts of `units`.
    pub fn of(units: &[Unit]) -> Self {
        let organs: BTreeSet<_> = units.iter().map(|u| u.organ).collect();
        let locations: BTreeSet<_> = units
            .iter()
            .flat_map(|u| u.locations.iter().map(move |l| (u.organ, l)))
            .collect();
        let symptoms: BTreeSet<_> = units.iter().map(|u| canonical(&u.symptom)).collect();
        let diagnoses: BTreeSet<_> = units
            .iter()
            .filter_map(|u| u.diagnosis.as_deref().map(canonical))
            .collect();
        Self {
            units: units.len(),
            organs: organs.len(),
            locations: locations.len(),
            unique_symptoms: symptoms.len(),
            unique_diagnoses: diagnoses.len(),
        }
    }
}

/// The statistics of a build.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BuildStats {
    pub totals: Counts,
    pub per_source: BTreeMap<SourceId, SourceStats>,
    /// Counts over the kept units of each source.
    pub per_source_counts: BTreeMap<SourceId, Counts>,
    /// Kept units per organ.
    pub per_organ: BTreeMap<String, usize>,
    /// The first few validation failures, for the build log.
    pub rejections: Vec<String>,
}
