//! The semantic unit `u = (s, d, o, a, b)`.

use std::fmt;

use same_schemas::vocab::{LocationKey, OrganKey};
use serde::{Deserialize, Serialize};

use crate::ontology::LocationSets;
use crate::ontology::text::canonical;

/// The source a unit was distilled from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceId {
    /// `cloud/data/curated.tsv`: cited common clinical knowledge.
    Curated,
    /// Disease Ontology `has symptom` × `disease has location`, inherited down is-a.
    DiseaseOntology,
    /// The human symptoms–disease network (Zhou et al. 2014) joined to DO locations.
    Hsdn,
    /// ICD-10-CM chapter R symptom codes that name a body site.
    Icd10cm,
    /// Symptom Ontology terms that name a body site.
    SymptomOntology,
    /// HPO phenotypes under an organ branch, with their lay synonyms.
    Hpo,
}

impl SourceId {
    /// All sources, in the builder's order of precedence for duplicates.
    pub const ALL: [SourceId; 6] = [
        SourceId::Curated,
        SourceId::DiseaseOntology,
        SourceId::Hsdn,
        SourceId::Icd10cm,
        SourceId::SymptomOntology,
        SourceId::Hpo,
    ];

    /// The snake_case name, as in the database file.
    pub fn as_str(self) -> &'static str {
        match self {
            SourceId::Curated => "curated",
            SourceId::DiseaseOntology => "disease_ontology",
            SourceId::Hsdn => "hsdn",
            SourceId::Icd10cm => "icd10cm",
            SourceId::SymptomOntology => "symptom_ontology",
            SourceId::Hpo => "hpo",
        }
    }
}

impl fmt::Display for SourceId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The text basis `b` of a unit: where it comes from, for traceability.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Basis {
    pub source: SourceId,
    /// The record in the source: a DOID, HPO id, ICD-10-CM code, or a citation.
    pub reference: String,
    /// A short excerpt of the source text the unit rests on.
    pub excerpt: String,
}

/// One semantic unit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Unit {
    /// Stable id: a digest of source, symptom, diagnosis and organ.
    pub id: String,
    /// `s`: the symptom or sign text, free of the diagnosis.
    pub symptom: String,
    /// `d`: the diagnosis anchor, when the source has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diagnosis: Option<String>,
    /// `o`: the target organ.
    pub organ: OrganKey,
    /// `a`: locations of `organ`, sorted; `whole` alone when none is more specific.
    pub locations: Vec<LocationKey>,
    /// `b`: the basis.
    pub basis: Basis,
}

/// Why a unit is invalid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UnitError {
    #[error("unit {id}: empty symptom")]
    EmptySymptom { id: String },
    #[error("unit {id}: the symptom `{symptom}` contains the diagnosis")]
    DiagnosisInSymptom { id: String, symptom: String },
    #[error("unit {id}: no locations")]
    NoLocations { id: String },
    #[error("unit {id}: `{location}` is not a location of `{organ}`")]
    UnknownLocation {
        id: String,
        organ: OrganKey,
        location: LocationKey,
    },
    #[error("unit {id}: locations are not sorted and distinct")]
    UnsortedLocations { id: String },
    #[error("unit {id}: the id does not match the content (expected {expected})")]
    WrongId { id: String, expected: String },
}

/// The length in hex digits of a unit id.
const ID_HEX: usize = 16;

impl Unit {
    /// A unit with its id computed and its locations sorted, deduplicated, and reduced to
    /// `whole` only when nothing more specific is given.
    pub fn new(
        symptom: &str,
        diagnosis: Option<&str>,
        organ: OrganKey,
        locations: impl IntoIterator<Item = LocationKey>,
        basis: Basis,
    ) -> Self {
        let symptom = symptom.split_whitespace().collect::<Vec<_>>().join(" ");
        let diagnosis = diagnosis
            .map(|d| d.split_whitespace().collect::<Vec<_>>().join(" "))
            .filter(|d| !d.is_empty());
        let mut unit = Self {
            id: String::new(),
            symptom,
            diagnosis,
            organ,
            locations: normalise_locations(locations),
            basis,
        };
        unit.id = unit.expected_id();
        unit
    }

    /// The key under which units count as duplicates: canonical symptom, diagnosis, organ.
    pub fn dedup_key(&self) -> (String, String, OrganKey) {
        (
            canonical(&self.symptom),
            self.diagnosis.as_deref().map(canonical).unwrap_or_default(),
            self.organ,
        )
    }

    fn expected_id(&self) -> String {
        let (s, d, o) = self.dedup_key();
        let digest =
            same_schemas::digest::sha256_hex(format!("{}\t{s}\t{d}\t{o}", self.basis.source));
        digest[..ID_HEX].to_owned()
    }

    /// Checks the unit against the ontology's location sets.
    pub fn validate(&self, locations: &LocationSets) -> Result<(), UnitError> {
        let id = || self.id.clone();
        let s = canonical(&self.symptom);
        if s.is_empty() {
            return Err(UnitError::EmptySymptom { id: id() });
        }
        if let Some(d) = self.diagnosis.as_deref().map(canonical)
            && !d.is_empty()
            && format!(" {s} ").contains(&format!(" {d} "))
        {
            return Err(UnitError::DiagnosisInSymptom {
                id: id(),
                symptom: self.symptom.clone(),
            });
        }
        if self.locations.is_empty() {
            return Err(UnitError::NoLocations { id: id() });
        }
        if self.locations.windows(2).any(|w| w[0] >= w[1]) {
            return Err(UnitError::UnsortedLocations { id: id() });
        }
        if let Some(l) = self
            .locations
            .iter()
            .find(|l| !locations.contains(self.organ, l))
        {
            return Err(UnitError::UnknownLocation {
                id: id(),
                organ: self.organ,
                location: l.clone(),
            });
        }
        let expected = self.expected_id();
        if expected != self.id {
            return Err(UnitError::WrongId { id: id(), expected });
        }
        Ok(())
    }

    /// Adds the locations of a duplicate.
    pub fn merge_locations(&mut self, other: &[LocationKey]) {
        let all = self
            .locations
            .drain(..)
            .chain(other.iter().cloned())
            .collect::<Vec<_>>();
        self.locations = normalise_locations(all);
    }
}

fn normalise_locations(locations: impl IntoIterator<Item = LocationKey>) -> Vec<LocationKey> {
    let mut v: Vec<LocationKey> = locations.into_iter().collect();
    v.sort();
    v.dedup();
    if v.len() > 1 {
        v.retain(|l| !l.is_whole());
    }
    if v.is_empty() {
        v.push(LocationKey::WHOLE);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ontology::Ontology;

    fn basis() -> Basis {
        Basis {
            source: SourceId::Curated,
            reference: "ref".into(),
            excerpt: "text".into(),
        }
    }

    fn key(k: &str) -> OrganKey {
        OrganKey::new(k).expect("vocabulary key")
    }

    fn loc(k: &str) -> LocationKey {
        LocationKey::new(k).expect("location key")
    }

    #[test]
    fn new_units_are_valid_and_normalised() {
        let o = Ontology::load().expect("ontology");
        let u = Unit::new(
            " right  upper quadrant pain ",
            Some("cholecystitis"),
            key("gallbladder"),
            [loc("neck"), loc("whole"), loc("fundus"), loc("neck")],
            basis(),
        );
        assert_eq!(u.symptom, "right upper quadrant pain");
        assert_eq!(u.locations, [loc("fundus"), loc("neck")]);
        assert_eq!(u.id.len(), ID_HEX);
        assert_eq!(u.validate(o.locations()), Ok(()));
        let whole = Unit::new("pain", None, key("liver"), [], basis());
        assert_eq!(whole.locations, [LocationKey::WHOLE]);
    }

    #[test]
    fn invalid_units_are_rejected() {
        let o = Ontology::load().expect("ontology");
        let leak = Unit::new(
            "pain from pancreatitis",
            Some("Pancreatitis"),
            key("pancreas"),
            [],
            basis(),
        );
        assert!(matches!(
            leak.validate(o.locations()),
            Err(UnitError::DiagnosisInSymptom { .. })
        ));
        let wrong = Unit::new("pain", None, key("liver"), [loc("knee")], basis());
        assert!(matches!(
            wrong.validate(o.locations()),
            Err(UnitError::UnknownLocation { .. })
        ));
        let mut tampered = Unit::new("pain", None, key("liver"), [], basis());
        tampered.symptom = "ache".into();
        assert!(matches!(
            tampered.validate(o.locations()),
            Err(UnitError::WrongId { .. })
        ));
    }
}
