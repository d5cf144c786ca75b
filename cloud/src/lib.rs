//! SAMe cloud stage: clinical semantics grounding (CSG).
//!
//! - [`ontology`]: the organ and location vocabulary of the grounding stage, with synonyms, lay
//!   terms, body regions and laterality, and a normaliser from free text to organ and location
//!   keys.
//! - [`db`]: the semantic prior database of units `u = (s, d, o, a, b)`, its builder from the
//!   public sources in `shared/data/semantic`, and its committed, compressed file format.

pub mod db;
pub mod ontology;
