//! Disease Ontology: `has symptom` and `disease has location` restrictions, plus the
//! disease–symptom report and the ICD-O anatomy table, inherited down is-a.
//!
//! A disease's symptoms are its own and all its ancestors' (a subclass inherits every
//! restriction). Its organs are its own locations, or else those of its nearest ancestors that
//! have any, so that a specific location is never diluted by a parent's broader one.

use std::collections::{BTreeMap, BTreeSet};

use super::super::BuildError;
use super::super::anatomy::{AnatomyResolver, Placement};
use super::super::inputs::{Inputs, tsv_rows};
use super::super::unit::{Basis, SourceId, Unit};
use crate::ontology::Ontology;

const HUMAN_DO: &str = "disease_ontology/HumanDO.tsv";
const ANONYMOUS: &str = "disease_ontology/DO-subClassOf-anonymous.tsv";
const DISEASE_SYMPTOM: &str = "disease_ontology/disease-symptom.tsv";
const ICDO_ANATOMY: &str = "disease_ontology/DO-ICDO-anatomy.tsv";

/// The diseases of DO with their inherited symptoms and organs.
#[derive(Debug, Default)]
pub struct DiseaseOntology {
    labels: BTreeMap<String, String>,
    parents: BTreeMap<String, BTreeSet<String>>,
    symptoms: BTreeMap<String, BTreeSet<String>>,
    locations: BTreeMap<String, Vec<(String, Placement)>>,
}

/// The fillers of `'<relation>' some X` in an OWL restriction list: quoted or bare labels,
/// including those inside `(A or B)` unions.
fn fillers(text: &str, relation: &str) -> Vec<String> {
    let needle = format!("'{relation}' some ");
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find(&needle) {
        rest = &rest[at + needle.len()..];
        let group = if let Some(inner) = rest.strip_prefix('(') {
            inner.split(')').next().unwrap_or("")
        } else {
            rest.split('|').next().unwrap_or("")
        };
        for part in group.split(" or ") {
            let quoted = part.trim().starts_with('\'');
            let label = part.trim().trim_matches('\'').trim();
            if !label.is_empty() && (quoted || !label.contains(' ')) {
                out.push(label.to_owned());
            }
        }
    }
    out
}

impl DiseaseOntology {
    /// Reads the DO reports and places every location on the vocabulary.
    pub fn load(
        inputs: &mut Inputs,
        anatomy: &AnatomyResolver,
        ontology: &Ontology,
    ) -> Result<Self, BuildError> {
        let mut d = Self::default();
        let text = inputs.text(HUMAN_DO)?;
        let rows = tsv_rows(HUMAN_DO, &text)?;
        let mut by_label = BTreeMap::new();
        for r in &rows {
            if let (Some(id), Some(label)) = (r.get(0), r.get(1)) {
                d.labels.insert(id.to_owned(), label.to_owned());
                by_label
                    .entry(label.to_owned())
                    .or_insert_with(|| id.to_owned());
            }
        }
        for r in &rows {
            if let (Some(id), Some(parent)) = (r.get(0), r.get(2).and_then(|p| by_label.get(p))) {
                d.parents
                    .entry(id.to_owned())
                    .or_default()
                    .insert(parent.clone());
            }
        }
        let text = inputs.text(ANONYMOUS)?;
        for r in tsv_rows(ANONYMOUS, &text)? {
            let (Some(id), Some(restrictions)) = (r.get(0), r.get(2)) else {
                continue;
            };
            for s in fillers(restrictions, "has symptom") {
                d.symptoms.entry(id.to_owned()).or_default().insert(s);
            }
            for l in fillers(restrictions, "disease has location") {
                for p in anatomy.place_label(&l, ontology) {
                    d.locations
                        .entry(id.to_owned())
                        .or_default()
                        .push((l.clone(), p));
                }
            }
        }
        let text = inputs.text(DISEASE_SYMPTOM)?;
        for r in tsv_rows(DISEASE_SYMPTOM, &text)? {
            if let (Some(id), Some(s)) = (r.get(0), r.get(3)) {
                d.symptoms
                    .entry(id.to_owned())
                    .or_default()
                    .insert(s.to_owned());
            }
        }
        let text = inputs.text(ICDO_ANATOMY)?;
        for r in tsv_rows(ICDO_ANATOMY, &text)? {
            let (Some(id), Some(uberon)) =
                (r.get(0), r.get(3).filter(|a| a.starts_with("UBERON:")))
            else {
                continue;
            };
            let label = anatomy.label_of(uberon).unwrap_or(uberon).to_owned();
            let entry = d.locations.entry(id.to_owned()).or_default();
            for p in anatomy.place(uberon) {
                if !entry.iter().any(|(_, q)| *q == p) {
                    entry.push((label.clone(), p));
                }
            }
        }
        Ok(d)
    }

    /// The label of a DOID.
    pub fn label(&self, id: &str) -> Option<&str> {
        self.labels.get(id).map(String::as_str)
    }

    /// A disease's own symptoms and all its ancestors'.
    pub fn symptoms(&self, id: &str) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        let mut seen = BTreeSet::new();
        let mut stack = vec![id.to_owned()];
        while let Some(d) = stack.pop() {
            if !seen.insert(d.clone()) {
                continue;
            }
            out.extend(self.symptoms.get(&d).into_iter().flatten().cloned());
            stack.extend(self.parents.get(&d).into_iter().flatten().cloned());
        }
        out
    }

    /// A disease's placed locations (with the DO location label), its own or else its nearest
    /// ancestors'.
    pub fn locations(&self, id: &str) -> Vec<(String, Placement)> {
        let mut seen = BTreeSet::new();
        let mut level = vec![id.to_owned()];
        while !level.is_empty() {
            let found: Vec<(String, Placement)> = level
                .iter()
                .flat_map(|d| self.locations.get(d).into_iter().flatten().cloned())
                .collect();
            if !found.is_empty() {
                return found;
            }
            seen.extend(level.iter().cloned());
            level = level
                .iter()
                .flat_map(|d| self.parents.get(d).into_iter().flatten())
                .filter(|p| !seen.contains(*p))
                .cloned()
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
        }
        Vec::new()
    }

    /// Units: every inherited symptom × every placed organ of each disease.
    pub fn units(&self) -> Vec<Unit> {
        let mut out = Vec::new();
        for (id, label) in &self.labels {
            let symptoms = self.symptoms(id);
            if symptoms.is_empty() {
                continue;
            }
            for (where_, placement) in self.locations(id) {
                for s in &symptoms {
                    let basis = Basis {
                        source: SourceId::DiseaseOntology,
                        reference: id.clone(),
                        excerpt: format!("{label}: has symptom {s}; disease has location {where_}"),
                    };
                    out.push(Unit::new(
                        s,
                        Some(label),
                        placement.organ,
                        placement.locations.iter().cloned(),
                        basis,
                    ));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::fillers;

    #[test]
    fn restriction_fillers_are_parsed() {
        let text = "'disease has location' some lung|'has symptom' some 'joint pain'|'has symptom' some fever|'disease has location' some ('zone of skin' or hypodermis)";
        assert_eq!(fillers(text, "has symptom"), ["joint pain", "fever"]);
        assert_eq!(
            fillers(text, "disease has location"),
            ["lung", "zone of skin", "hypodermis"]
        );
    }
}
