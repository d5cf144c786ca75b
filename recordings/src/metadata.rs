//! What a recording says about itself: the SAMe version, the host, the assets in use and the
//! configuration, stored as MCAP metadata records.
//!
//! | record name | keys |
//! |---|---|
//! | `same.recording` | `same_version`, `host`, `schema_version` |
//! | `same.asset` (one per asset) | `kind`, `name`, `version`, `sha256` |
//! | `same.config` | the configuration, flattened to dotted keys |

use std::collections::BTreeMap;

use same_schemas::{AssetKind, AssetRef, SCHEMA_VERSION, Validate, ValidationError};

/// Name of the metadata record that identifies the recording software and host.
pub const RECORDING_RECORD: &str = "same.recording";
/// Name of the metadata records that pin one asset each.
pub const ASSET_RECORD: &str = "same.asset";
/// Name of the metadata record holding the configuration.
pub const CONFIG_RECORD: &str = "same.config";

/// The provenance of a recording, written once at its start.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RecordingMetadata {
    /// Version of the SAMe software that recorded, for example `0.1.0`.
    pub same_version: String,
    /// The recording machine: its host name or a pseudonymous host id.
    pub host: String,
    /// The assets (prior, semantic DB, body model, models) in use, pinned by SHA-256.
    pub assets: Vec<AssetRef>,
    /// The recorder's effective configuration, flattened to dotted keys (`zenoh.mode`).
    pub config: BTreeMap<String, String>,
}

/// Why metadata could not be written or read back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetadataError {
    #[error("metadata field `{0}` must not be empty")]
    Empty(&'static str),
    #[error("asset {index}: {error}")]
    InvalidAsset {
        index: usize,
        error: ValidationError,
    },
    #[error("the recording has no `{RECORDING_RECORD}` metadata record")]
    MissingRecord,
    #[error("metadata record `{record}` lacks the key `{key}`")]
    MissingKey {
        record: &'static str,
        key: &'static str,
    },
    #[error("metadata record `{record}`, key `{key}`: `{value}` is not valid")]
    BadValue {
        record: &'static str,
        key: &'static str,
        value: String,
    },
}

impl RecordingMetadata {
    /// Checks that the version and host are given and every asset is well formed.
    pub fn validate(&self) -> Result<(), MetadataError> {
        if self.same_version.is_empty() {
            return Err(MetadataError::Empty("same_version"));
        }
        if self.host.is_empty() {
            return Err(MetadataError::Empty("host"));
        }
        for (index, asset) in self.assets.iter().enumerate() {
            asset
                .validate()
                .map_err(|error| MetadataError::InvalidAsset { index, error })?;
        }
        Ok(())
    }

    /// The metadata records, in the order they are written.
    pub(crate) fn to_records(&self) -> Vec<mcap::records::Metadata> {
        let map = |pairs: &[(&str, &str)]| -> BTreeMap<String, String> {
            pairs
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect()
        };
        let schema_version = SCHEMA_VERSION.to_string();
        let mut records = vec![mcap::records::Metadata {
            name: RECORDING_RECORD.to_owned(),
            metadata: map(&[
                ("same_version", &self.same_version),
                ("host", &self.host),
                ("schema_version", &schema_version),
            ]),
        }];
        for asset in &self.assets {
            let kind = asset_kind_str(asset.kind);
            records.push(mcap::records::Metadata {
                name: ASSET_RECORD.to_owned(),
                metadata: map(&[
                    ("kind", &kind),
                    ("name", &asset.name),
                    ("version", &asset.version),
                    ("sha256", &asset.sha256),
                ]),
            });
        }
        records.push(mcap::records::Metadata {
            name: CONFIG_RECORD.to_owned(),
            metadata: self.config.clone(),
        });
        records
    }

    /// Rebuilds the metadata from a recording's metadata records, in file order.
    pub(crate) fn from_records(records: &[mcap::records::Metadata]) -> Result<Self, MetadataError> {
        let recording = records
            .iter()
            .find(|r| r.name == RECORDING_RECORD)
            .ok_or(MetadataError::MissingRecord)?;
        let get = |record: &'static str, m: &BTreeMap<String, String>, key: &'static str| {
            m.get(key)
                .cloned()
                .ok_or(MetadataError::MissingKey { record, key })
        };
        let mut out = RecordingMetadata {
            same_version: get(RECORDING_RECORD, &recording.metadata, "same_version")?,
            host: get(RECORDING_RECORD, &recording.metadata, "host")?,
            assets: Vec::new(),
            config: BTreeMap::new(),
        };
        for record in records {
            match record.name.as_str() {
                ASSET_RECORD => {
                    let m = &record.metadata;
                    let kind = get(ASSET_RECORD, m, "kind")?;
                    out.assets.push(AssetRef {
                        kind: parse_asset_kind(&kind).ok_or(MetadataError::BadValue {
                            record: ASSET_RECORD,
                            key: "kind",
                            value: kind,
                        })?,
                        name: get(ASSET_RECORD, m, "name")?,
                        version: get(ASSET_RECORD, m, "version")?,
                        sha256: get(ASSET_RECORD, m, "sha256")?,
                    });
                }
                CONFIG_RECORD => out.config.extend(record.metadata.clone()),
                _ => {}
            }
        }
        Ok(out)
    }
}

/// The asset kind's name, as serde writes it (`semantic_db`).
fn asset_kind_str(kind: AssetKind) -> String {
    match serde_json::to_value(kind) {
        Ok(serde_json::Value::String(s)) => s,
        _ => format!("{kind:?}"),
    }
}

fn parse_asset_kind(s: &str) -> Option<AssetKind> {
    serde_json::from_value(serde_json::Value::String(s.to_owned())).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asset_kind_names_match_serde() {
        assert_eq!(asset_kind_str(AssetKind::SemanticDb), "semantic_db");
        let kinds = [
            AssetKind::Prior,
            AssetKind::SemanticDb,
            AssetKind::BodyModel,
            AssetKind::Model,
            AssetKind::Config,
        ];
        for kind in kinds {
            assert_eq!(parse_asset_kind(&asset_kind_str(kind)), Some(kind));
        }
        assert_eq!(parse_asset_kind("weights"), None);
    }

    #[test]
    fn records_round_trip() {
        let meta = RecordingMetadata {
            same_version: "0.1.0".into(),
            host: "edge-7".into(),
            assets: vec![AssetRef {
                kind: AssetKind::Prior,
                name: "ari-prior".into(),
                version: "3".into(),
                sha256: "ab".repeat(32),
            }],
            config: BTreeMap::from([("zenoh.mode".to_owned(), "peer".to_owned())]),
        };
        assert_eq!(meta.validate(), Ok(()));
        assert_eq!(
            RecordingMetadata::from_records(&meta.to_records()),
            Ok(meta)
        );
    }

    #[test]
    fn rejects_bad_asset_hash() {
        let meta = RecordingMetadata {
            same_version: "0.1.0".into(),
            host: "h".into(),
            assets: vec![AssetRef {
                kind: AssetKind::Model,
                name: "m".into(),
                version: "1".into(),
                sha256: "xyz".into(),
            }],
            config: BTreeMap::new(),
        };
        assert!(matches!(
            meta.validate(),
            Err(MetadataError::InvalidAsset { index: 0, .. })
        ));
    }
}
