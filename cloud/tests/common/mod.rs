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
    let root = std::env::var_os("SAME_MODELS_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/same/models"))
        })?;
    let dir = root.join(name);
    if dir.join(file).is_file() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI must fetch the models first (deploy/fetch-models.sh)"
    );
    eprintln!(
        "SKIPPED: no {name} model in {} (run deploy/fetch-models.sh)",
        dir.display()
    );
    None
}
