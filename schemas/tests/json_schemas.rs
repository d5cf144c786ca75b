//! The checked-in JSON Schemas under `schemas/json/` must match the types.
//! Regenerate them with `SAME_BLESS=1 cargo test -p same-schemas --test json_schemas`.

use std::path::PathBuf;

use same_schemas::{MessageKind, schema};

#[test]
fn checked_in_schemas_match_the_types() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("json");
    let bless = std::env::var_os("SAME_BLESS").is_some();
    let mut drifted = Vec::new();
    for kind in MessageKind::ALL {
        let path = dir.join(schema::file_name(kind));
        let want = schema::json_schema_text(kind);
        if bless {
            std::fs::create_dir_all(&dir).expect("create schemas/json");
            std::fs::write(&path, &want).expect("write schema");
            continue;
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        if have != want {
            drifted.push(path.display().to_string());
        }
    }
    assert!(
        drifted.is_empty(),
        "JSON Schemas drifted from the types: {drifted:?}; run SAME_BLESS=1 cargo test -p same-schemas --test json_schemas"
    );
}

#[test]
fn schemas_name_the_organ_whitelist() {
    let text = schema::json_schema_text(MessageKind::Target);
    assert!(
        text.contains("\"kidney_right\""),
        "the organ enum is in the schema"
    );
    assert!(text.contains("schema_version"));
}
