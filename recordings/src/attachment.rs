//! Attachment names: the configuration file as `config/<file name>`, small assets as
//! `assets/<sha256>/<file name>` (keyed by content hash, so each is stored once).

const CONFIG_PREFIX: &str = "config/";
const ASSET_PREFIX: &str = "assets/";

/// Largest asset stored as an attachment, bytes. Larger assets are pinned by hash only
/// (in the `same.asset` metadata).
pub const MAX_ASSET_BYTES: usize = 16 * 1024 * 1024;

/// What an attachment holds, read from its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AttachmentRole {
    /// The configuration file the recorder ran with.
    Config { file_name: String },
    /// An asset, with the lowercase hex SHA-256 of its bytes.
    Asset { sha256: String, file_name: String },
    /// An attachment of another tool.
    Other,
}

impl AttachmentRole {
    /// The role of an attachment from its name.
    pub fn from_name(name: &str) -> Self {
        if let Some(file_name) = name.strip_prefix(CONFIG_PREFIX) {
            return AttachmentRole::Config {
                file_name: file_name.to_owned(),
            };
        }
        if let Some((sha256, file_name)) = name
            .strip_prefix(ASSET_PREFIX)
            .and_then(|r| r.split_once('/'))
            && same_schemas::envelope::check_sha256(sha256).is_ok()
        {
            return AttachmentRole::Asset {
                sha256: sha256.to_owned(),
                file_name: file_name.to_owned(),
            };
        }
        AttachmentRole::Other
    }
}

/// Whether a file name is usable inside an attachment name: non-empty, no `/`, at most 255 bytes.
pub(crate) fn valid_file_name(name: &str) -> bool {
    !name.is_empty() && name.len() <= 255 && !name.contains('/')
}

pub(crate) fn config_name(file_name: &str) -> String {
    format!("{CONFIG_PREFIX}{file_name}")
}

pub(crate) fn asset_name(sha256: &str, file_name: &str) -> String {
    format!("{ASSET_PREFIX}{sha256}/{file_name}")
}

pub(crate) use same_schemas::digest::sha256_hex;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        assert_eq!(
            AttachmentRole::from_name(&config_name("same.toml")),
            AttachmentRole::Config {
                file_name: "same.toml".into()
            }
        );
        let sha = sha256_hex(b"prior");
        assert_eq!(
            AttachmentRole::from_name(&asset_name(&sha, "prior.json")),
            AttachmentRole::Asset {
                sha256: sha,
                file_name: "prior.json".into()
            }
        );
        assert_eq!(
            AttachmentRole::from_name("assets/nothex/x"),
            AttachmentRole::Other
        );
        assert_eq!(
            AttachmentRole::from_name("thumbnail.png"),
            AttachmentRole::Other
        );
    }

    #[test]
    fn file_names_without_slashes() {
        assert!(valid_file_name("a.toml"));
        assert!(!valid_file_name(""));
        assert!(!valid_file_name("../a"));
    }
}
