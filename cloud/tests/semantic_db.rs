//! The semantic prior database: determinism, validation, round trip, statistics, and the
//! committed asset.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use same_cloud::db::{self, BuildOptions, Database, Manifest, SourceId, StoreError};
use same_cloud::ontology::Ontology;

fn curated_only() -> BuildOptions {
    BuildOptions {
        sources: BTreeSet::from([SourceId::Curated]),
    }
}

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn semantic_dir() -> PathBuf {
    crate_dir().join("../../shared/data/semantic")
}

#[test]
fn curated_build_is_deterministic_and_valid() {
    let a = db::build(Path::new("/nonexistent"), &curated_only()).expect("curated build");
    let b = db::build(Path::new("/nonexistent"), &curated_only()).expect("curated build");
    assert_eq!(
        a.database.to_bytes().expect("bytes"),
        b.database.to_bytes().expect("bytes")
    );
    assert!(a.inputs.is_empty(), "the curated table is compiled in");
    let ontology = Ontology::load().expect("ontology");
    for u in a.database.units() {
        assert_eq!(u.validate(ontology.locations()), Ok(()), "{u:?}");
        assert!(
            !u.basis.reference.is_empty(),
            "every curated row carries a citation"
        );
    }
}

#[test]
fn statistics_add_up() {
    let built = db::build(Path::new("/nonexistent"), &curated_only()).expect("curated build");
    let s = &built.stats;
    let units = built.database.units();
    assert_eq!(s.totals.units, units.len());
    let curated = &s.per_source[&SourceId::Curated];
    assert_eq!(
        curated.emitted,
        curated.rejected + curated.duplicates + curated.kept
    );
    assert_eq!(curated.kept, units.len());
    assert_eq!(s.per_organ.values().sum::<usize>(), units.len());
    let organs: BTreeSet<_> = units.iter().map(|u| u.organ).collect();
    assert_eq!(s.totals.organs, organs.len());
    assert!(s.totals.unique_symptoms <= s.totals.units);
}

#[test]
fn excluding_the_curated_table_leaves_it_out() {
    let options = BuildOptions::default().with_curated(false);
    assert!(!options.sources.contains(&SourceId::Curated));
    assert!(BuildOptions::default().sources.contains(&SourceId::Curated));
}

#[test]
fn write_then_load_round_trips_with_manifest() {
    let built = db::build(Path::new("/nonexistent"), &curated_only()).expect("curated build");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("semantic_db_v1.jsonl.zst");
    let manifest = db::write_with_manifest(&built, &path).expect("write");
    let loaded = Database::load(&path).expect("load");
    assert_eq!(loaded, built.database);
    let bytes = std::fs::read(&path).expect("read back");
    assert_eq!(manifest.output, db::FileDigest::of(&bytes));
    let text = std::fs::read_to_string(dir.path().join("semantic_db_v1.manifest.json"))
        .expect("manifest written beside the database");
    let parsed: Manifest = serde_json::from_str(&text).expect("manifest parses");
    assert_eq!(parsed, manifest);
}

#[test]
fn loading_a_foreign_file_is_a_typed_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.jsonl.zst");
    let header = b"{\"format\":\"other\",\"version\":1,\"units\":0}\n";
    let bytes = zstd::encode_all(&header[..], 3).expect("encode");
    std::fs::write(&path, bytes).expect("write");
    assert!(matches!(
        Database::load(&path),
        Err(StoreError::Format { .. })
    ));
    assert!(matches!(
        Database::load(&dir.path().join("missing")),
        Err(StoreError::Io { .. })
    ));
}

#[test]
fn committed_database_is_valid_and_matches_its_manifest() {
    let path = crate_dir().join(db::DEFAULT_DB_PATH);
    let database = Database::load(&path).expect("committed database loads");
    let ontology = Ontology::load().expect("ontology");
    for u in database.units() {
        assert_eq!(u.validate(ontology.locations()), Ok(()), "{u:?}");
    }
    let manifest: Manifest = serde_json::from_str(
        &std::fs::read_to_string(crate_dir().join("assets/semantic_db_v1.manifest.json"))
            .expect("manifest"),
    )
    .expect("manifest parses");
    let bytes = std::fs::read(&path).expect("database bytes");
    assert_eq!(manifest.output, db::FileDigest::of(&bytes));
    assert_eq!(manifest.stats.totals.units, database.units().len());
}

#[test]
fn disease_ontology_build_is_deterministic() {
    let Some(dir) = same_schemas::local::require(semantic_dir(), same_schemas::local::SHARED)
    else {
        return;
    };
    let options = BuildOptions {
        sources: BTreeSet::from([SourceId::DiseaseOntology, SourceId::Hsdn]),
    };
    let a = db::build(&dir, &options).expect("build");
    let b = db::build(&dir, &options).expect("build");
    assert_eq!(
        a.database.to_bytes().expect("bytes"),
        b.database.to_bytes().expect("bytes")
    );
    assert_eq!(a.inputs, b.inputs);
    assert!(a.stats.per_source[&SourceId::DiseaseOntology].kept > 0);
}
