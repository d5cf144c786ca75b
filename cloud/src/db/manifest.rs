//! The build manifest written beside the database file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::store::{FileDigest, StoreError, write_file};
use super::{Built, FORMAT, FORMAT_VERSION};

/// The manifest file name replaces the database's `.jsonl.zst` with this.
pub const MANIFEST_SUFFIX: &str = ".manifest.json";

/// What a database file was built from and what it holds. No timestamps: rebuilding from
/// the same sources gives the same manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub format_version: u32,
    /// `same-cloud <crate version>`.
    pub builder: String,
    pub sources_included: Vec<String>,
    /// Source files read, by path relative to `shared/data/semantic`.
    pub inputs: BTreeMap<String, FileDigest>,
    /// SHA-256 of the compiled-in curated and ontology tables.
    pub tables: BTreeMap<String, FileDigest>,
    pub stats: super::BuildStats,
    /// The database file name and digest.
    pub output_file: String,
    pub output: FileDigest,
}

/// The manifest path of a database path: `x.jsonl.zst` → `x.manifest.json`.
pub fn manifest_path(db_path: &Path) -> PathBuf {
    let name = db_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = name.strip_suffix(".jsonl.zst").unwrap_or(&name);
    db_path.with_file_name(format!("{stem}{MANIFEST_SUFFIX}"))
}

/// Writes the database to `db_path` and its manifest beside it; returns the manifest.
pub fn write_with_manifest(built: &Built, db_path: &Path) -> Result<Manifest, StoreError> {
    let output = built.database.write(db_path)?;
    let tables = [
        (
            "cloud/data/curated.tsv",
            include_str!("../../data/curated.tsv"),
        ),
        (
            "cloud/data/organ_terms.tsv",
            include_str!("../../data/organ_terms.tsv"),
        ),
        (
            "cloud/data/regions.tsv",
            include_str!("../../data/regions.tsv"),
        ),
        (
            "schemas/data/locations_extra.tsv",
            same_schemas::vocab::LOCATIONS_EXTRA_TSV,
        ),
    ]
    .into_iter()
    .map(|(name, text)| (name.to_owned(), FileDigest::of(text.as_bytes())))
    .collect();
    let manifest = Manifest {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        builder: format!("same-cloud {}", env!("CARGO_PKG_VERSION")),
        sources_included: built
            .stats
            .per_source
            .keys()
            .map(|s| s.as_str().to_owned())
            .collect(),
        inputs: built.inputs.clone(),
        tables,
        stats: built.stats.clone(),
        output_file: db_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        output,
    };
    let path = manifest_path(db_path);
    let mut json = serde_json::to_vec_pretty(&manifest).map_err(|e| StoreError::Format {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    json.push(b'\n');
    write_file(&path, &json)?;
    Ok(manifest)
}
