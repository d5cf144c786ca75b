//! Sentence embeddings for retrieval.
//!
//! [`MiniLm`] runs all-MiniLM-L6-v2 (a 6-layer BERT) with candle on the CPU: mean pooling over
//! the attention mask and L2 normalisation, as sentence-transformers does. The output of every
//! embedder is an [`Embeddings`] matrix whose rows have unit norm, which is what the index
//! ([`crate::index`]) searches.

pub(crate) mod minilm;
pub(crate) mod vectors;

pub use minilm::{BATCH_SIZE, EmbedError, MiniLm};
pub use vectors::{Embeddings, VectorsError};
