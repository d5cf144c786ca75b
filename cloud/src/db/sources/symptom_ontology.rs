//! Symptom Ontology: symptoms whose name or synonyms name a body site or region.

use super::super::BuildError;
use super::super::inputs::Inputs;
use super::super::unit::{Basis, SourceId, Unit};
use super::{mentions, obo};
use crate::ontology::Ontology;

const SYMP_OBO: &str = "symptom_ontology/symp.obo";

/// Units of every SYMP term (and synonym) that names an organ or region.
pub fn units(inputs: &mut Inputs, ontology: &Ontology) -> Result<Vec<Unit>, BuildError> {
    let text = inputs.text(SYMP_OBO)?;
    let mut out = Vec::new();
    for term in obo::terms(&text) {
        let names = std::iter::once(term.name.as_str())
            .chain(term.synonyms.iter().map(|s| s.text.as_str()));
        for name in names {
            let excerpt = if term.definition.is_empty() {
                term.name.clone()
            } else {
                format!("{}: {}", term.name, term.definition)
            };
            let basis = Basis {
                source: SourceId::SymptomOntology,
                reference: term.id.clone(),
                excerpt,
            };
            out.extend(mentions::units(ontology, name, &basis));
        }
    }
    Ok(out)
}
