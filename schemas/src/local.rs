//! Where this machine keeps SAMe's local files: the fetched models and the caches; and how a
//! test or benchmark reports a local input that is missing.

use std::path::{Path, PathBuf};

/// The models directory: `$SAME_MODELS_DIR`, else `~/.cache/same/models` (what
/// `same models fetch` and `deploy/fetch-models.sh` fill).
pub fn models_dir() -> PathBuf {
    match std::env::var_os("SAME_MODELS_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => cache_dir().join("models"),
    }
}

/// SAMe's cache root, `~/.cache/same` (`./.cache/same` without `HOME`).
pub fn cache_dir() -> PathBuf {
    let home = std::env::var_os("HOME").map_or_else(|| PathBuf::from("."), PathBuf::from);
    home.join(".cache").join("same")
}

/// Whether this is a CI run (`CI` set, as `.ci/run` does).
pub fn in_ci() -> bool {
    std::env::var_os("CI").is_some()
}

/// A local input of a test or benchmark (a fetched model, a file of `../shared`):
/// `Some(path)` when it exists. Otherwise, under CI, **panics** naming `provided_by`, the step
/// that provides it; elsewhere prints `SKIPPED: …` to stderr and returns `None`, so that the
/// caller skips.
pub fn require(path: impl AsRef<Path>, provided_by: &str) -> Option<PathBuf> {
    let path = path.as_ref();
    if path.exists() {
        return Some(path.to_owned());
    }
    assert!(
        !in_ci(),
        "{} is missing; under CI it must be there: {provided_by}",
        path.display()
    );
    eprintln!("SKIPPED: {} is missing ({provided_by})", path.display());
    None
}

/// The step that fetches the models, for [`require`].
pub const FETCH_MODELS: &str = "run `bash deploy/fetch-models.sh` (the first step of .ci/run)";

/// The step that provides `../shared`, for [`require`].
pub const SHARED: &str =
    "check out the shared data beside the repository as ../shared (.ci/run expects it there)";
