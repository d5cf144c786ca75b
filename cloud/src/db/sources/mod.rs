//! The source importers, one module per source.

pub mod curated;
pub mod disease_ontology;
pub mod hpo;
pub mod hsdn;
pub mod icd10cm;
mod mentions;
mod obo;
pub mod symptom_ontology;
