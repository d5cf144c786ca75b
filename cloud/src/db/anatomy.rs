//! Resolves UBERON anatomy (by id or label) to organ keys and locations of the vocabulary,
//! through the UBERON closure and the UBERON ids of `organs.tsv` and `locations.tsv`.

use std::collections::BTreeMap;

use same_schemas::vocab::{LocationKey, OrganKey};
use serde::Deserialize;

use super::BuildError;
use super::inputs::{Inputs, tsv_rows};
use crate::ontology::{MentionKind, Ontology};

pub(super) const UBERON_JSON: &str = "uberon_mondo/UBERON-ontology-v2026-04-01.json";
const ORGANS_TSV: &str = "organs.tsv";
const LOCATIONS_TSV: &str = "locations.tsv";

#[derive(Debug, Deserialize)]
struct UberonTerm {
    label: String,
    #[serde(default)]
    synonyms: Vec<String>,
    #[serde(default)]
    deprecated: bool,
    #[serde(default)]
    ancestors: BTreeMap<String, u32>,
}

/// An organ with the locations a piece of anatomy points to within it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    pub organ: OrganKey,
    pub locations: Vec<LocationKey>,
}

/// The UBERON-to-vocabulary resolver.
#[derive(Debug)]
pub struct AnatomyResolver {
    terms: BTreeMap<String, UberonTerm>,
    by_label: BTreeMap<String, String>,
    /// UBERON id → the organs it stands for (an unsided class stands for both sides).
    organ_ids: BTreeMap<String, Vec<OrganKey>>,
    /// UBERON id → (organ, location) rows of locations.tsv.
    location_ids: BTreeMap<String, Vec<(OrganKey, LocationKey)>>,
}

impl AnatomyResolver {
    /// Reads UBERON, organs.tsv and locations.tsv.
    pub fn load(inputs: &mut Inputs, ontology: &Ontology) -> Result<Self, BuildError> {
        let json = inputs.bytes(UBERON_JSON)?;
        let terms: BTreeMap<String, UberonTerm> = serde_json::from_slice(&json)
            .map_err(|e| BuildError::parse(UBERON_JSON, e.line(), e.to_string()))?;
        let mut by_label = BTreeMap::new();
        for (id, t) in terms.iter().filter(|(_, t)| !t.deprecated) {
            by_label
                .entry(t.label.to_lowercase())
                .or_insert_with(|| id.clone());
        }
        for (id, t) in terms.iter().filter(|(_, t)| !t.deprecated) {
            for s in &t.synonyms {
                by_label
                    .entry(s.to_lowercase())
                    .or_insert_with(|| id.clone());
            }
        }
        let mut organ_ids: BTreeMap<String, Vec<OrganKey>> = BTreeMap::new();
        let text = inputs.text(ORGANS_TSV)?;
        for row in tsv_rows(ORGANS_TSV, &text)? {
            let Some(organ) = row.get(0).and_then(OrganKey::new) else {
                continue;
            };
            for col in [2, 15] {
                if let Some(id) = row.get(col).filter(|s| s.starts_with("UBERON:")) {
                    organ_ids.entry(id.to_owned()).or_default().push(organ);
                }
            }
        }
        let mut location_ids: BTreeMap<String, Vec<(OrganKey, LocationKey)>> = BTreeMap::new();
        let text = inputs.text(LOCATIONS_TSV)?;
        for row in tsv_rows(LOCATIONS_TSV, &text)? {
            let (Some(organ), Some(key), Some(id)) =
                (row.get(0).and_then(OrganKey::new), row.get(1), row.get(5))
            else {
                continue;
            };
            let bare = key.rsplit('.').next().and_then(LocationKey::new);
            if let Some(loc) = bare.filter(|l| ontology.locations().contains(organ, l))
                && id.starts_with("UBERON:")
                && !loc.is_whole()
            {
                location_ids
                    .entry(id.to_owned())
                    .or_default()
                    .push((organ, loc));
            }
        }
        Ok(Self {
            terms,
            by_label,
            organ_ids,
            location_ids,
        })
    }

    /// The UBERON id of a label or synonym (case-insensitive).
    pub fn id_of(&self, label: &str) -> Option<&str> {
        self.by_label
            .get(&label.trim().to_lowercase())
            .map(String::as_str)
    }

    /// The label of a UBERON id.
    pub fn label_of(&self, id: &str) -> Option<&str> {
        self.terms.get(id).map(|t| t.label.as_str())
    }

    /// The organs of the vocabulary that `id` is (part of), nearest first in the closure,
    /// with the locations it matches within each. Empty when it lies under no organ.
    pub fn place(&self, id: &str) -> Vec<Placement> {
        let Some(term) = self.terms.get(id) else {
            return Vec::new();
        };
        let closure =
            std::iter::once((id, 0)).chain(term.ancestors.iter().map(|(a, d)| (a.as_str(), *d)));
        let mut nearest: Option<u32> = None;
        let mut organs: Vec<OrganKey> = Vec::new();
        for (ancestor, distance) in closure {
            if let Some(os) = self.organ_ids.get(ancestor) {
                match nearest {
                    Some(n) if distance > n => continue,
                    Some(n) if distance == n => organs.extend(os),
                    _ => {
                        nearest = Some(distance);
                        organs = os.clone();
                    }
                }
            }
        }
        organs.sort();
        organs.dedup();
        organs
            .into_iter()
            .map(|organ| Placement {
                organ,
                locations: self.locations_within(id, term, organ),
            })
            .collect()
    }

    fn locations_within(&self, id: &str, term: &UberonTerm, organ: OrganKey) -> Vec<LocationKey> {
        let closure =
            std::iter::once((id, 0)).chain(term.ancestors.iter().map(|(a, d)| (a.as_str(), *d)));
        let mut best: Option<(u32, Vec<LocationKey>)> = None;
        for (ancestor, distance) in closure {
            let here: Vec<LocationKey> = self
                .location_ids
                .get(ancestor)
                .into_iter()
                .flatten()
                .filter(|(o, _)| *o == organ)
                .map(|(_, l)| l.clone())
                .collect();
            if !here.is_empty() && best.as_ref().is_none_or(|(d, _)| distance < *d) {
                best = Some((distance, here));
            }
        }
        best.map(|(_, l)| l).unwrap_or_default()
    }

    /// Places an anatomy label: through UBERON when it is a UBERON label or synonym, else
    /// through the ontology's organ terms.
    pub fn place_label(&self, label: &str, ontology: &Ontology) -> Vec<Placement> {
        if let Some(id) = self.id_of(label) {
            let placed = self.place(id);
            if !placed.is_empty() {
                return placed;
            }
        }
        ontology
            .organ_mentions(label)
            .into_iter()
            .filter(|m| m.kind == MentionKind::Organ)
            .map(|m| Placement {
                organ: m.organ,
                locations: m.locations,
            })
            .collect()
    }
}
