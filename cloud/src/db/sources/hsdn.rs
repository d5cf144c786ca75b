//! The human symptoms–disease network (Zhou et al. 2014, mapped to DO): MEDLINE co-occurrence
//! of MeSH symptoms and diseases, placed on organs through the disease's DO locations.

use super::super::BuildError;
use super::super::inputs::{Inputs, tsv_rows};
use super::super::unit::{Basis, SourceId, Unit};
use super::disease_ontology::DiseaseOntology;

const SYMPTOMS_DO: &str = "hsdn/symptoms-DO.tsv";

/// Units: each symptom–disease pair × each organ of the disease.
pub fn units(
    inputs: &mut Inputs,
    disease_ontology: &DiseaseOntology,
) -> Result<Vec<Unit>, BuildError> {
    let text = inputs.text(SYMPTOMS_DO)?;
    let mut out = Vec::new();
    for r in tsv_rows(SYMPTOMS_DO, &text)? {
        let (Some(symptom), Some(cooccurs), Some(tfidf), Some(doid), Some(disease)) =
            (r.get(0), r.get(2), r.get(3), r.get(6), r.get(7))
        else {
            continue;
        };
        for (where_, placement) in disease_ontology.locations(doid) {
            let basis = Basis {
                source: SourceId::Hsdn,
                reference: doid.to_owned(),
                excerpt: format!(
                    "{symptom} co-occurs with {disease} in {cooccurs} MEDLINE records (TF-IDF {tfidf}); {disease} has location {where_}"
                ),
            };
            out.push(Unit::new(
                symptom,
                Some(disease),
                placement.organ,
                placement.locations.iter().cloned(),
                basis,
            ));
        }
    }
    Ok(out)
}
