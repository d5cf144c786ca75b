//! Shared set-up of the integration tests that need the fetched models.

use std::path::PathBuf;

/// The fetched MiniLM directory: `$SAME_MODELS_DIR/minilm`, else `~/.cache/same/models/minilm`.
/// `None` (the caller skips, saying so) when it is absent; in CI (`CI` set) the models are
/// fetched by `.ci/run`, so their absence fails the test instead.
pub fn model_dir() -> Option<PathBuf> {
    let root = std::env::var_os("SAME_MODELS_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/same/models"))
        })?;
    let dir = root.join("minilm");
    if dir.join("model.safetensors").is_file() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI must fetch the models first (deploy/fetch-models.sh)"
    );
    eprintln!(
        "SKIPPED: no MiniLM model in {} (run deploy/fetch-models.sh)",
        dir.display()
    );
    None
}
