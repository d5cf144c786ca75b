//! Units from symptom texts that name a body site themselves ("right upper quadrant pain",
//! "hepatomegaly"), placed by the ontology's normaliser.

use super::super::unit::{Basis, Unit};
use crate::ontology::Ontology;

/// One unit per organ that `symptom` names, with the locations it names.
pub fn units(ontology: &Ontology, symptom: &str, basis: &Basis) -> Vec<Unit> {
    let mut seen = Vec::new();
    let mut out = Vec::new();
    for m in ontology.organ_mentions(symptom) {
        if seen.contains(&m.organ) {
            continue;
        }
        seen.push(m.organ);
        out.push(Unit::new(
            symptom,
            None,
            m.organ,
            m.locations,
            basis.clone(),
        ));
    }
    out
}
