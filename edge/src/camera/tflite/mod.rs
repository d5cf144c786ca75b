//! TFLite models without the TFLite runtime: a bounds-checked reader of the `.tflite`
//! flatbuffer ([`schema`]) and a small candle interpreter ([`Interpreter`]) for the operators
//! of the BlazePose models: CONV_2D, DEPTHWISE_CONV_2D, ADD, PAD, MAX_POOL_2D,
//! RESIZE_BILINEAR, RESHAPE, LOGISTIC, CONCATENATION, DEPTH_TO_SPACE, with fused
//! activations, and the constant-only DENSIFY (sparse weights) and DEQUANTIZE (float16
//! weights), which run once at load time.

mod densify;
pub mod flatbuffer;
pub mod graph;
mod interpreter;
pub mod schema;
pub mod write;

use std::path::Path;

pub use flatbuffer::FlatbufferError;
pub use graph::Graph;
pub use interpreter::{ConvPath, Interpreter, Output};

/// What can go wrong while reading or running a TFLite model.
#[derive(Debug, thiserror::Error)]
pub enum TfliteError {
    /// The file could not be read.
    #[error("{path}: {reason}")]
    Io { path: String, reason: String },
    /// The bytes are not a TFLite flatbuffer (identifier `TFL3` at byte 4).
    #[error("not a TFLite model (no `TFL3` identifier at byte 4)")]
    NotTflite,
    /// A read outside the buffer or an impossible offset.
    #[error(transparent)]
    Flatbuffer(#[from] FlatbufferError),
    /// An operator this interpreter does not run.
    #[error("operator {node}: {op} is not supported")]
    UnsupportedOp { node: usize, op: String },
    /// A tensor element type this interpreter does not handle.
    #[error("tensor `{tensor}`: element type {code} is not supported")]
    UnsupportedType { tensor: String, code: u8 },
    /// A structurally valid file whose content is inconsistent.
    #[error("invalid model: {0}")]
    Invalid(String),
    /// The input has the wrong number of values.
    #[error("input has {found} values, the model takes {expected}")]
    Input { found: usize, expected: usize },
    /// An operator failed while running.
    #[error("operator {node} ({op}) failed: {reason}")]
    Run {
        node: usize,
        op: &'static str,
        reason: String,
    },
}

/// Reads and prepares the model at `path`.
pub fn load(path: &Path) -> Result<Interpreter, TfliteError> {
    let bytes = std::fs::read(path).map_err(|e| TfliteError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    Interpreter::new(schema::decode(&bytes)?)
}
