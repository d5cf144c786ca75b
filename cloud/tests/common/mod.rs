//! Shared set-up of the integration tests that need the fetched models.

use std::path::PathBuf;

/// The fetched MiniLM directory: `$SAME_MODELS_DIR/minilm`, else `~/.cache/same/models/minilm`.
/// `None` (the caller skips, saying so) when it is absent; in CI (`CI` set) the models are
/// fetched by `.ci/run`, so their absence fails the test instead.
#[allow(dead_code)]
pub fn model_dir() -> Option<PathBuf> {
    fetched("minilm", "model.safetensors")
}

/// The models directory holding the fetched SmolLM2 GGUF (`smollm2/…gguf`), on the same terms
/// as [`model_dir`].
#[allow(dead_code)]
pub fn llm_models_root() -> Option<PathBuf> {
    fetched("smollm2", "SmolLM2-135M-Instruct.Q4_1.gguf")
        .and_then(|d| d.parent().map(PathBuf::from))
}

/// `root/name` when `root/name/file` exists; see [`model_dir`].
fn fetched(name: &str, file: &str) -> Option<PathBuf> {
    let dir = same_schemas::local::models_dir().join(name);
    same_schemas::local::require(dir.join(file), same_schemas::local::FETCH_MODELS)?;
    Some(dir)
}

/// `../shared/REL` beside the repository, on the terms of [`same_schemas::local::require`].
#[allow(dead_code)]
pub fn shared(rel: &str) -> Option<PathBuf> {
    same_schemas::local::require(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../shared")
            .join(rel),
        same_schemas::local::SHARED,
    )
}
