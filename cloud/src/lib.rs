//! SAMe cloud stage: clinical semantics grounding (CSG).
//!
//! - [`ontology`]: the organ and location vocabulary of the grounding stage, with synonyms, lay
//!   terms, body regions and laterality, and a normaliser from free text to organ and location
//!   keys.
//! - [`db`]: the semantic prior database of units `u = (s, d, o, a, b)`, its builder from the
//!   public sources in `shared/data/semantic`, and its committed, compressed file format.
//! - [`embed`]: sentence embeddings (all-MiniLM-L6-v2 on candle).
//! - [`index`]: exact and approximate nearest-neighbour search over unit embeddings, with an
//!   on-disk cache of the database's embedding matrix.
//! - [`lexical`]: the BM25 baseline over the same unit texts.
//! - [`llm`]: the local LLM (quantized GGUF on candle) and its grammar-constrained refinement
//!   of retrieval.
//! - [`eval`]: the CSG metrics, as the reference scorer computes them.
//! - [`ground`]: complaint → ranked organs, locations, task and evidence, and its JSON-lines
//!   batch format.

pub mod db;
pub mod embed;
pub mod eval;
pub mod ground;
pub mod index;
pub mod lexical;
pub mod llm;
pub mod ontology;
