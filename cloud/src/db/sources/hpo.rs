//! Human Phenotype Ontology: phenotypes under an organ branch, with their lay synonyms.
//!
//! An organ branch is a term named "Abnormality of the <organ>" / "Abnormal <organ> ..."
//! whose name the ontology places on exactly one structure (one organ, or both sides of a
//! paired one). Every term below it takes its organs from its nearest branch ancestors; the
//! locations come from the term's own name where it names one.

use std::collections::{BTreeMap, BTreeSet};

use same_schemas::vocab::OrganKey;

use super::super::BuildError;
use super::super::inputs::Inputs;
use super::super::unit::{Basis, SourceId, Unit};
use super::obo::{self, Term};
use crate::ontology::{MentionKind, Ontology};

const HP_OBO: &str = "hpo/hp.obo";
/// HPO asks products to show its version.
const HPO_VERSION: &str = "HPO 2025-01-16";

/// The organs of a branch-root name, if it is one.
fn branch_organs(ontology: &Ontology, name: &str) -> Option<BTreeSet<OrganKey>> {
    let lower = name.to_lowercase();
    let rest = lower
        .strip_prefix("abnormality of the ")
        .or_else(|| lower.strip_prefix("abnormal "))?;
    let mentions = ontology.organ_mentions(rest);
    let first = mentions.first()?;
    let organs: BTreeSet<OrganKey> = mentions
        .iter()
        .filter(|m| m.kind == MentionKind::Organ && m.start == first.start)
        .map(|m| m.organ)
        .collect();
    let single_structure = mentions.iter().all(|m| m.start == first.start);
    (single_structure && !organs.is_empty()).then_some(organs)
}

/// Units of every phenotype under an organ branch.
pub fn units(inputs: &mut Inputs, ontology: &Ontology) -> Result<Vec<Unit>, BuildError> {
    let text = inputs.text(HP_OBO)?;
    let terms: Vec<Term> = obo::terms(&text);
    let by_id: BTreeMap<&str, &Term> = terms.iter().map(|t| (t.id.as_str(), t)).collect();
    let branches: BTreeMap<&str, BTreeSet<OrganKey>> = terms
        .iter()
        .filter_map(|t| branch_organs(ontology, &t.name).map(|o| (t.id.as_str(), o)))
        .collect();
    let mut out = Vec::new();
    for term in &terms {
        if branches.contains_key(term.id.as_str()) {
            continue;
        }
        let organs = nearest_branch(term, &by_id, &branches);
        if organs.is_empty() {
            continue;
        }
        let excerpt = if term.definition.is_empty() {
            format!("{} ({HPO_VERSION})", term.name)
        } else {
            format!("{}: {} ({HPO_VERSION})", term.name, term.definition)
        };
        let basis = Basis {
            source: SourceId::Hpo,
            reference: term.id.clone(),
            excerpt,
        };
        let names = std::iter::once(term.name.as_str()).chain(
            term.synonyms
                .iter()
                .filter(|s| s.layperson)
                .map(|s| s.text.as_str()),
        );
        for name in names {
            for &organ in &organs {
                let locations = ontology.locations_in(organ, &term.name);
                out.push(Unit::new(name, None, organ, locations, basis.clone()));
            }
        }
    }
    Ok(out)
}

/// The organs of the nearest branch roots above `term` (breadth-first over is_a).
fn nearest_branch(
    term: &Term,
    by_id: &BTreeMap<&str, &Term>,
    branches: &BTreeMap<&str, BTreeSet<OrganKey>>,
) -> BTreeSet<OrganKey> {
    let mut seen = BTreeSet::new();
    let mut level: Vec<&str> = term.is_a.iter().map(String::as_str).collect();
    while !level.is_empty() {
        let found: BTreeSet<OrganKey> = level
            .iter()
            .flat_map(|id| branches.get(id).into_iter().flatten().copied())
            .collect();
        if !found.is_empty() {
            return found;
        }
        seen.extend(level.iter().copied());
        level = level
            .iter()
            .filter_map(|id| by_id.get(id))
            .flat_map(|t| t.is_a.iter().map(String::as_str))
            .filter(|id| !seen.contains(id))
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
    }
    BTreeSet::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branch_roots_name_one_structure() {
        let o = Ontology::load().expect("ontology");
        let liver = branch_organs(&o, "Abnormality of the liver").expect("liver branch");
        assert_eq!(
            liver.into_iter().collect::<Vec<_>>(),
            [OrganKey::new("liver").expect("key")]
        );
        let kidney = branch_organs(&o, "Abnormal kidney morphology").expect("kidney branch");
        assert_eq!(kidney.len(), 2);
        assert!(branch_organs(&o, "Abnormality of the liver and spleen").is_none());
        assert!(branch_organs(&o, "Hepatomegaly").is_none());
    }
}
