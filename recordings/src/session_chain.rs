//! The files of one session: each file that is not its session's first names, in its
//! `same.signing` record, the final chain head of the previous file
//! ([`crate::hashchain::PrevHead`]). [`verify_links`] follows those links back through the
//! files beside it (`<prefix>-<session>-<seq>.mcap`, the names [`crate::rotate`] gives) to the
//! first, so a removed, replaced or reordered file is found; [`session_predecessors`] lists
//! the earlier files, for an audit of a session that spans files.

use std::path::{Path, PathBuf};

use crate::hashchain::{
    ChainLink, Head, PrevHead, SIGNATURE_RECORD, SIGNING_RECORD, parse_head, parse_signature,
    short_hex, signed_message,
};
use crate::signing::PublicKey;

/// What [`verify_links`] found about a file's predecessors in its session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkState {
    /// The session's first file, or every previous file back to the first is present and
    /// chains: `files` files in all.
    Complete { files: u32 },
    /// The recorder did not know the previous file's head (for example after a restart).
    Unknown { reason: String },
    /// A previous file is missing, changed, renamed or out of order.
    Broken { reason: String },
}

/// Follows `link` (of the file at `path`) back through the session's previous files, which
/// are looked up beside it by the rotation file name (`<prefix>-<session>-<seq>.mcap`):
/// each must carry the session and index that precede, and a final signed head equal to the
/// `prev_head` its successor names.
pub fn verify_links(path: &Path, link: &ChainLink) -> LinkState {
    let mut current = path.to_path_buf();
    let mut link = link.clone();
    let mut key: Option<PublicKey> = None;
    loop {
        let expected = match link.prev {
            PrevHead::None if link.file_index == 0 => {
                return LinkState::Complete {
                    files: count(path, &current),
                };
            }
            PrevHead::None => {
                return LinkState::Broken {
                    reason: format!(
                        "`{}` is file {} of session {} but names no previous file",
                        current.display(),
                        link.file_index,
                        link.session
                    ),
                };
            }
            PrevHead::Unknown => {
                return LinkState::Unknown {
                    reason: format!(
                        "the recorder did not know the head of the file before `{}`",
                        current.display()
                    ),
                };
            }
            PrevHead::Known(h) => h,
        };
        let Some(prev_path) = predecessor_path(&current, link.file_index) else {
            return LinkState::Broken {
                reason: format!(
                    "`{}` is file {} of session {}, but its name is not `<prefix>-<session>-{:04}.mcap`",
                    current.display(),
                    link.file_index,
                    link.session,
                    link.file_index
                ),
            };
        };
        let prev = match final_record_of(&prev_path) {
            Ok(p) => p,
            Err(why) => {
                return LinkState::Broken {
                    reason: format!(
                        "file {} of session {} (`{}`), which `{}` chains to, {why}",
                        link.file_index - 1,
                        link.session,
                        prev_path.display(),
                        current.display()
                    ),
                };
            }
        };
        let broken = |why: String| LinkState::Broken {
            reason: format!(
                "`{}` does not chain to `{}`: {why}",
                current.display(),
                prev_path.display()
            ),
        };
        if prev.link.session != link.session || prev.link.file_index + 1 != link.file_index {
            return broken(format!(
                "it is file {} of session {}, not file {} of session {}",
                prev.link.file_index,
                prev.link.session,
                link.file_index - 1,
                link.session
            ));
        }
        if prev.head != expected {
            return broken(format!(
                "its final head is {}, the next file names {} (a file was removed, replaced or reordered)",
                short_hex(&prev.head),
                short_hex(&expected)
            ));
        }
        if let Some(k) = prev.key {
            if !prev.signature_ok {
                return broken("its final signature does not verify".into());
            }
            if key.is_some_and(|later| later != k) {
                return broken(format!("it is signed by another key ({k})"));
            }
            key = Some(k);
        }
        current = prev_path;
        link = prev.link;
    }
}

/// How many files from `start` back to `first`, by their indexes in the names.
fn count(start: &Path, first: &Path) -> u32 {
    let idx = |p: &Path| file_index_of(p).unwrap_or(0);
    idx(start).saturating_sub(idx(first)) + 1
}

/// `<prefix>-<session>-<index - 1>.mcap` beside `<prefix>-<session>-<index>.mcap`.
fn predecessor_path(path: &Path, index: u32) -> Option<PathBuf> {
    let stem = path.file_stem()?.to_str()?;
    let (head, seq) = stem.rsplit_once('-')?;
    if seq.parse::<u32>().ok()? != index || index == 0 {
        return None;
    }
    Some(path.with_file_name(format!("{head}-{:04}.mcap", index - 1)))
}

/// The final record of a finished file, read through its summary's metadata index.
struct FinalRecord {
    link: ChainLink,
    head: Head,
    key: Option<PublicKey>,
    signature_ok: bool,
}

fn final_record_of(path: &Path) -> Result<FinalRecord, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot be read ({e})"))?;
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| format!("is not a readable recording ({e})"))?
        .ok_or("has no summary (cut off?)")?;
    let mut signing = None;
    let mut fin = None;
    for index in &summary.metadata_indexes {
        if index.name != SIGNING_RECORD && index.name != SIGNATURE_RECORD {
            continue;
        }
        let m = mcap::read::metadata(&bytes, index)
            .map_err(|e| format!("has an unreadable metadata record ({e})"))?;
        if m.name == SIGNING_RECORD {
            signing = Some(m.metadata);
        } else {
            fin = Some(m.metadata);
        }
    }
    let signing = signing.ok_or("has no same.signing record")?;
    let fin = fin.ok_or("has no final same.signature record")?;
    let link =
        ChainLink::from_signing_record(&signing).ok_or("has a malformed same.signing record")?;
    let head = fin
        .get("head")
        .and_then(|h| parse_head(h))
        .ok_or("has a malformed same.signature record")?;
    let records: u64 = fin
        .get("records")
        .and_then(|r| r.parse().ok())
        .ok_or("has a malformed same.signature record")?;
    let key = match signing.get("public_key") {
        Some(k) => Some(PublicKey::from_hex(k).map_err(|e| e.to_string())?),
        None => None,
    };
    let signature_ok = match (key, fin.get("signature").and_then(|s| parse_signature(s))) {
        (Some(k), Some(s)) => k.verify(&signed_message(&head, records, true), &s),
        _ => false,
    };
    Ok(FinalRecord {
        link,
        head,
        key,
        signature_ok,
    })
}

/// The files of the session before `path` that lie beside it (`<prefix>-<session>-<seq>.mcap`,
/// found by name), oldest first: at most `max` of them, ending at the first that is missing.
pub fn session_predecessors(path: &Path, max: usize) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut current = path.to_path_buf();
    while out.len() < max {
        let Some(index) = file_index_of(&current) else {
            break;
        };
        let Some(prev) = predecessor_path(&current, index) else {
            break;
        };
        if !prev.is_file() {
            break;
        }
        out.push(prev.clone());
        current = prev;
    }
    out.reverse();
    out
}

/// The rotation sequence in a file name `<prefix>-<session>-<seq>.mcap`.
fn file_index_of(path: &Path) -> Option<u32> {
    path.file_stem()?.to_str()?.rsplit_once('-')?.1.parse().ok()
}
