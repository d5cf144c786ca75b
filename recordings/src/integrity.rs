//! Integrity of a recording: its MCAP structure and CRCs, and its hash chain and signature.
//!
//! [`verify`] walks the file from its first byte to its last:
//! - **Structure and CRCs.** The start and end magic; every record's framing; every chunk's
//!   uncompressed CRC (decompressing it, at most [`MAX_CHUNK_BYTES`]); every attachment's CRC;
//!   the data section CRC of the Data End record (all bytes before it); the footer's summary
//!   CRC (the summary section and the footer up to the CRC), and that the footer points at
//!   the summary that follows Data End. Any failure is a [`Corruption`]: "corrupt at chunk N
//!   (offset O)", or a file cut off, which `same recover` rebuilds.
//! - **Chain and signature** ([`crate::hashchain`]). The chain recomputed over the records in
//!   file order, compared with every `same.checkpoint` and the final `same.signature`, whose
//!   Ed25519 signatures are checked with the key the `same.signing` record names. The result
//!   is a [`SignatureState`]; whether the key is trusted is [`SignatureState::trust`].
//! - **Session links** ([`crate::session_chain`]): a file that is not its session's first
//!   names the final head of the previous file; the previous files are looked up beside it,
//!   back to the first, so a removed or reordered file is found.

use std::path::{Path, PathBuf};

use mcap::records::{Record, op};

use crate::hashchain::{
    CHECKPOINT_RECORD, ChainLink, ChainRecord, HashChain, Head, RECOVERED_RECORD, SIGNATURE_RECORD,
    SIGNING_RECORD, parse_head, parse_signature, short_hex, signed_message,
};
use crate::session_chain::{LinkState, verify_links};
use crate::signing::PublicKey;

/// The largest uncompressed chunk [`verify`] decompresses, bytes (the writer's chunks are
/// about 1 MiB plus one message).
pub const MAX_CHUNK_BYTES: u64 = 256 * 1024 * 1024;

/// Opcode and length of an MCAP record's framing, bytes.
const RECORD_PREFIX: usize = 9;
/// A footer record: framing, summary start, summary offset start, summary CRC.
const FOOTER_RECORD_LEN: usize = RECORD_PREFIX + 8 + 8 + 4;

/// How a recording's bytes are broken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Corruption {
    #[error("not an MCAP recording: it does not start with the MCAP magic")]
    NotMcap,
    #[error(
        "the recording is cut off at offset {offset} ({what}); run `same recover FILE` to rebuild what is complete"
    )]
    Truncated { offset: u64, what: String },
    #[error("corrupt at chunk {chunk} (offset {offset}): {why}")]
    Chunk {
        chunk: u64,
        offset: u64,
        why: String,
    },
    #[error("corrupt at offset {offset}: {why}")]
    Record { offset: u64, why: String },
    #[error(
        "corrupt data section: the Data End record at offset {offset} holds CRC {stored:08x}, the bytes before it give {computed:08x}"
    )]
    DataCrc {
        offset: u64,
        stored: u32,
        computed: u32,
    },
    #[error("corrupt summary section or footer (offset {offset}): {why}")]
    Summary { offset: u64, why: String },
}

impl Corruption {
    /// Whether the file looks cut off (rather than changed).
    pub fn is_truncation(&self) -> bool {
        matches!(self, Corruption::Truncated { .. })
    }
}

/// Where a record sits: its number in the chain (from 1) and the file offset of the record,
/// or of the chunk holding it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordPlace {
    pub record: u64,
    /// The chunk holding it (from 0), `None` for a record outside chunks.
    pub chunk: Option<u64>,
    pub offset: u64,
}

impl std::fmt::Display for RecordPlace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.chunk {
            Some(c) => write!(
                f,
                "record {} (in chunk {c} at offset {})",
                self.record, self.offset
            ),
            None => write!(f, "record {} (at offset {})", self.record, self.offset),
        }
    }
}

/// What the chain and signature of a recording say.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SignatureState {
    /// Signed by `key`: the chain matches every checkpoint and the final signature.
    Signed {
        key: PublicKey,
        records: u64,
        checkpoints: u64,
    },
    /// Signed by `key` through record `signed_records`; the records after it are not signed
    /// (a file rebuilt by `same recover`, or one its recorder never closed).
    SignedPrefix {
        key: PublicKey,
        signed_records: u64,
        records: u64,
        reason: String,
    },
    /// Not signed (the chain, where present, matches).
    Unsigned { reason: String, records: u64 },
    /// The signature or chain does not hold.
    Invalid {
        reason: String,
        /// The first record not covered by a checkpoint that holds.
        first_bad: Option<RecordPlace>,
    },
}

/// Whether a recording's signer is one the caller trusts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Trust {
    /// No trusted keys were given.
    NotAsked,
    Trusted,
    /// Not signed by a trusted key (or not signed at all, or only in part), and why.
    Untrusted(String),
}

impl SignatureState {
    /// The signer checked against `trusted` (no keys: [`Trust::NotAsked`]).
    pub fn trust(&self, trusted: &[PublicKey]) -> Trust {
        if trusted.is_empty() {
            return Trust::NotAsked;
        }
        match self {
            SignatureState::Signed { key, .. } if trusted.contains(key) => Trust::Trusted,
            SignatureState::Signed { key, .. } => Trust::Untrusted(format!(
                "signed by {key}, which is not among the {} trusted key(s)",
                trusted.len()
            )),
            SignatureState::SignedPrefix {
                key,
                signed_records,
                records,
                ..
            } => Trust::Untrusted(format!(
                "only records 1..{signed_records} of {records} are signed (by {key}{})",
                if trusted.contains(key) {
                    ", trusted"
                } else {
                    ", not trusted"
                }
            )),
            SignatureState::Unsigned { .. } => Trust::Untrusted("the recording is unsigned".into()),
            SignatureState::Invalid { reason, .. } => Trust::Untrusted(reason.clone()),
        }
    }

    /// One line for people.
    pub fn describe(&self) -> String {
        match self {
            SignatureState::Signed {
                key,
                records,
                checkpoints,
            } => format!(
                "signed by {key} (public key {}); chain of {records} records intact, {checkpoints} checkpoints",
                key.to_hex()
            ),
            SignatureState::SignedPrefix {
                key,
                signed_records,
                records,
                reason,
            } => format!(
                "signed by {key} through record {signed_records} of {records}; records {}..{records} UNSIGNED ({reason})",
                signed_records + 1
            ),
            SignatureState::Unsigned { reason, records } => {
                format!("UNSIGNED ({reason}); {records} records")
            }
            SignatureState::Invalid { reason, first_bad } => match first_bad {
                Some(p) => format!("SIGNATURE INVALID: {reason}; the chain breaks at {p}"),
                None => format!("SIGNATURE INVALID: {reason}"),
            },
        }
    }

    /// Whether the chain or signature is broken.
    pub fn is_invalid(&self) -> bool {
        matches!(self, SignatureState::Invalid { .. })
    }
}

/// What [`verify`] found in a recording that is not corrupt.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verified {
    pub chunks: u64,
    pub signature: SignatureState,
    /// The file's place in its session (from `same.signing`); `None` when it has none.
    pub link: Option<ChainLink>,
    /// The final chain head the file declares in `same.signature`, when it has one.
    pub final_head: Option<Head>,
}

/// Checks the structure, CRCs, chain and signature of a recording held in memory.
///
/// Every CRC is checked before the bytes it covers are parsed: first the framing of the data
/// section and its CRC, then the summary section and footer, then each chunk's uncompressed
/// CRC before its records are read.
pub fn verify(bytes: &[u8]) -> Result<Verified, Corruption> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(Corruption::NotMcap);
    }
    let ends_whole =
        bytes.len() >= 2 * mcap::MAGIC.len() + FOOTER_RECORD_LEN && bytes.ends_with(mcap::MAGIC);

    // The data section's framing, to its Data End record, and its CRC.
    let mut pos = mcap::MAGIC.len();
    let (data_end, summary_start) = loop {
        let (opcode, body, end) = frame(bytes, pos, ends_whole)?;
        if opcode == op::DATA_END {
            let Ok(Record::DataEnd(d)) = mcap::parse_record(opcode, body) else {
                return Err(Corruption::Record {
                    offset: pos as u64,
                    why: "a malformed Data End record".into(),
                });
            };
            let computed = crc32fast::hash(&bytes[..pos]);
            if d.data_section_crc != computed {
                // Say which chunk, when a chunk's own CRC fails too.
                locate_bad_chunk(bytes, pos)?;
                return Err(Corruption::DataCrc {
                    offset: pos as u64,
                    stored: d.data_section_crc,
                    computed,
                });
            }
            break (pos, end);
        }
        pos = end;
    };
    check_summary(bytes, summary_start)?;

    // The records, each chunk's CRC before its records, and the chain.
    let mut chain = ChainCheck::default();
    let mut pos = mcap::MAGIC.len();
    let mut chunk_index = 0u64;
    while pos < data_end {
        let (opcode, body, end) = frame(bytes, pos, ends_whole)?;
        if pos == mcap::MAGIC.len() && opcode != op::HEADER {
            return Err(Corruption::Record {
                offset: pos as u64,
                why: format!("the first record is opcode 0x{opcode:02x}, not a Header"),
            });
        }
        let record = mcap::parse_record(opcode, body).map_err(|e| Corruption::Record {
            offset: pos as u64,
            why: format!("record 0x{opcode:02x} does not parse: {e}"),
        })?;
        match record {
            Record::Chunk { header, data } => {
                let bad = |why: String| Corruption::Chunk {
                    chunk: chunk_index,
                    offset: pos as u64,
                    why,
                };
                let content = chunk_content(&header, &data).map_err(bad)?;
                let mut inner = 0;
                while inner < content.len() {
                    let (op, body, next) = frame(&content, inner, true)
                        .map_err(|e| bad(format!("inside the chunk: {e}")))?;
                    let r = mcap::parse_record(op, body).map_err(|e| {
                        bad(format!(
                            "record 0x{op:02x} at {inner} in the chunk does not parse: {e}"
                        ))
                    })?;
                    chain.record(&r, Some(chunk_index), pos as u64);
                    inner = next;
                }
                chunk_index += 1;
            }
            Record::Footer(_)
            | Record::ChunkIndex(_)
            | Record::AttachmentIndex(_)
            | Record::MetadataIndex(_)
            | Record::Statistics(_)
            | Record::SummaryOffset(_) => {
                return Err(Corruption::Record {
                    offset: pos as u64,
                    why: "a summary record before the Data End record".into(),
                });
            }
            Record::Header(_) if pos != mcap::MAGIC.len() => {
                return Err(Corruption::Record {
                    offset: pos as u64,
                    why: "a second Header record".into(),
                });
            }
            r => chain.record(&r, None, pos as u64),
        }
        pos = end;
    }
    let (signature, link, final_head) = chain.finish();
    Ok(Verified {
        chunks: chunk_index,
        signature,
        link,
        final_head,
    })
}

/// The first chunk before `data_end` whose framing or uncompressed CRC fails, as an error;
/// `Ok` when every chunk holds (only their headers and compressed bytes are read).
fn locate_bad_chunk(bytes: &[u8], data_end: usize) -> Result<(), Corruption> {
    let mut pos = mcap::MAGIC.len();
    let mut chunk = 0;
    while pos < data_end {
        let (opcode, body, end) = frame(bytes, pos, true)?;
        if opcode == op::CHUNK {
            let bad = |why: String| Corruption::Chunk {
                chunk,
                offset: pos as u64,
                why,
            };
            match mcap::parse_record(opcode, body) {
                Ok(Record::Chunk { header, data }) => {
                    chunk_content(&header, &data).map_err(bad)?;
                }
                Ok(_) => {}
                Err(e) => return Err(bad(format!("its header does not parse: {e}"))),
            }
            chunk += 1;
        }
        pos = end;
    }
    Ok(())
}

/// A chunk's records, decompressed (at most [`MAX_CHUNK_BYTES`]) and checked against its
/// uncompressed CRC.
fn chunk_content<'a>(
    header: &mcap::records::ChunkHeader,
    data: &'a [u8],
) -> Result<std::borrow::Cow<'a, [u8]>, String> {
    if header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!(
            "it claims {} uncompressed bytes, more than the {MAX_CHUNK_BYTES} read",
            header.uncompressed_size
        ));
    }
    if header.uncompressed_crc == 0 {
        return Err("it has no CRC".into());
    }
    let size = header.uncompressed_size as usize;
    let content = match header.compression.as_str() {
        "" => std::borrow::Cow::Borrowed(data),
        "zstd" => std::borrow::Cow::Owned(
            zstd::bulk::decompress(data, size).map_err(|e| format!("zstd: {e}"))?,
        ),
        other => return Err(format!("unsupported compression `{other}`")),
    };
    if content.len() != size {
        return Err(format!(
            "it holds {} uncompressed bytes, its header says {size}",
            content.len()
        ));
    }
    let computed = crc32fast::hash(&content);
    if computed != header.uncompressed_crc {
        return Err(format!(
            "its CRC is {:08x}, its bytes give {computed:08x}",
            header.uncompressed_crc
        ));
    }
    Ok(content)
}

/// Reads and verifies a recording file.
pub fn verify_file(path: &Path) -> Result<Verified, FileError> {
    let bytes = std::fs::read(path).map_err(|source| FileError::Read {
        path: path.display().to_string(),
        source,
    })?;
    verify(&bytes).map_err(|corruption| FileError::Corrupt {
        path: path.display().to_string(),
        corruption,
    })
}

/// Why a recording file could not be verified.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot read recording `{path}`: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("`{path}`: {corruption}")]
    Corrupt {
        path: String,
        corruption: Corruption,
    },
}

/// The record framed at `pos`: opcode, body and the offset after it.
fn frame(bytes: &[u8], pos: usize, ends_whole: bool) -> Result<(u8, &[u8], usize), Corruption> {
    let cut = |what: &str| {
        if ends_whole {
            Corruption::Record {
                offset: pos as u64,
                why: format!("{what} (the file ends whole, so a length is wrong)"),
            }
        } else {
            Corruption::Truncated {
                offset: pos as u64,
                what: what.to_owned(),
            }
        }
    };
    let Some(prefix) = bytes.get(pos..pos + RECORD_PREFIX) else {
        return Err(cut("no Data End record: the data section ends mid-record"));
    };
    let opcode = prefix[0];
    let mut len = [0u8; 8];
    len.copy_from_slice(&prefix[1..]);
    let len = u64::from_le_bytes(len);
    let end = usize::try_from(len)
        .ok()
        .and_then(|l| (pos + RECORD_PREFIX).checked_add(l))
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| {
            cut(&format!(
                "record 0x{opcode:02x} of {len} bytes runs past the end of the file"
            ))
        })?;
    Ok((opcode, &bytes[pos + RECORD_PREFIX..end], end))
}

/// Checks the summary section (from `start`, right after Data End), the footer and the end
/// magic.
fn check_summary(bytes: &[u8], start: usize) -> Result<(), Corruption> {
    let bad = |offset: usize, why: String| Corruption::Summary {
        offset: offset as u64,
        why,
    };
    let magic = mcap::MAGIC.len();
    if bytes.len() < start + FOOTER_RECORD_LEN + magic || !bytes.ends_with(mcap::MAGIC) {
        return Err(Corruption::Truncated {
            offset: start as u64,
            what: "the summary section or footer is missing".into(),
        });
    }
    let footer_at = bytes.len() - magic - FOOTER_RECORD_LEN;
    let footer = &bytes[footer_at..bytes.len() - magic];
    if footer[0] != op::FOOTER || footer[1..9] != 20u64.to_le_bytes() {
        return Err(bad(footer_at, "no Footer record where it belongs".into()));
    }
    let le64 = |b: &[u8]| {
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        u64::from_le_bytes(a)
    };
    let summary_start = le64(&footer[9..17]);
    let summary_offset_start = le64(&footer[17..25]);
    let mut crc = [0u8; 4];
    crc.copy_from_slice(&footer[25..29]);
    let stored = u32::from_le_bytes(crc);
    let has_summary = footer_at > start;
    if (has_summary && summary_start != start as u64) || (!has_summary && summary_start != 0) {
        return Err(bad(
            footer_at,
            format!("the footer's summary start {summary_start} is not {start}"),
        ));
    }
    if summary_offset_start != 0
        && (summary_offset_start < start as u64 || summary_offset_start > footer_at as u64)
    {
        return Err(bad(
            footer_at,
            format!(
                "the footer's summary offset start {summary_offset_start} is outside the summary"
            ),
        ));
    }
    if stored == 0 {
        return Err(bad(footer_at, "the footer has no summary CRC".into()));
    }
    let computed = crc32fast::hash(&bytes[start..footer_at + RECORD_PREFIX + 16]);
    if computed != stored {
        return Err(bad(
            start,
            format!("the summary CRC is {stored:08x}, the bytes give {computed:08x}"),
        ));
    }
    // The CRC holds: now the records between Data End and the footer.
    let mut pos = start;
    while pos < footer_at {
        let (opcode, body, end) = frame(bytes, pos, true)?;
        if end > footer_at {
            return Err(bad(pos, "a summary record runs into the footer".into()));
        }
        match opcode {
            op::SCHEMA
            | op::CHANNEL
            | op::CHUNK_INDEX
            | op::ATTACHMENT_INDEX
            | op::METADATA_INDEX
            | op::STATISTICS
            | op::SUMMARY_OFFSET => {}
            other => {
                return Err(bad(
                    pos,
                    format!("record 0x{other:02x} does not belong in a summary"),
                ));
            }
        }
        mcap::parse_record(opcode, body)
            .map_err(|e| bad(pos, format!("record 0x{opcode:02x} does not parse: {e}")))?;
        pos = end;
    }
    Ok(())
}

/// The chain recomputed while walking the records, with what the carrier records say.
#[derive(Debug, Default)]
struct ChainCheck {
    chain: HashChain,
    /// The signing record, once read: its key (when signed) and link.
    signing: Option<(Option<PublicKey>, Option<ChainLink>)>,
    checkpoints: u64,
    /// Records covered by the last checkpoint that held.
    good_records: u64,
    /// Where the first record after the last good checkpoint is.
    first_unchecked: Option<RecordPlace>,
    final_head: Option<Head>,
    recovered: Option<u64>,
    /// The first problem found.
    invalid: Option<(String, Option<RecordPlace>)>,
}

impl ChainCheck {
    fn fail(&mut self, reason: String) {
        if self.invalid.is_none() {
            let at = self.first_unchecked;
            self.invalid = Some((reason, at));
        }
    }

    fn record(&mut self, record: &Record<'_>, chunk: Option<u64>, offset: u64) {
        if let Record::Metadata(m) = record {
            match m.name.as_str() {
                CHECKPOINT_RECORD | SIGNATURE_RECORD => {
                    self.checkpoint(&m.name, &m.metadata);
                    return;
                }
                RECOVERED_RECORD => {
                    self.recovered = Some(
                        m.metadata
                            .get("signed_records")
                            .and_then(|v| v.parse().ok())
                            .unwrap_or(0),
                    );
                    return;
                }
                _ => {}
            }
        }
        let Some(chained) = ChainRecord::of(record) else {
            return;
        };
        if self.final_head.is_some() && self.recovered.is_none() {
            self.fail("a record after the final signature".into());
        }
        self.chain.push(&chained);
        if self.first_unchecked.is_none() {
            self.first_unchecked = Some(RecordPlace {
                record: self.chain.records(),
                chunk,
                offset,
            });
        }
        let signing = match record {
            Record::Metadata(m) if m.name == SIGNING_RECORD => Some(m),
            _ => None,
        };
        if let Some(m) = signing {
            if self.signing.is_some() {
                self.fail("a second same.signing record".into());
            } else {
                let key = m.metadata.get("public_key").map(|k| PublicKey::from_hex(k));
                let key = match (m.metadata.get("state").map(String::as_str), key) {
                    (Some("signed"), Some(Ok(k))) => Some(k),
                    (Some("unsigned"), None) => None,
                    _ => {
                        self.fail("the same.signing record is malformed".into());
                        None
                    }
                };
                self.signing = Some((key, ChainLink::from_signing_record(&m.metadata)));
            }
        }
    }

    fn checkpoint(&mut self, name: &str, m: &std::collections::BTreeMap<String, String>) {
        let final_ = name == SIGNATURE_RECORD;
        let head = m.get("head").and_then(|h| parse_head(h));
        let records: Option<u64> = m.get("records").and_then(|r| r.parse().ok());
        let (Some(head), Some(records)) = (head, records) else {
            self.fail(format!("a malformed {name} record"));
            return;
        };
        if records != self.chain.records() || head != self.chain.head() {
            self.fail(format!(
                "the {name} record for records 1..{records} holds head {}, the records give {} over 1..{}",
                short_hex(&head),
                short_hex(&self.chain.head()),
                self.chain.records()
            ));
            return;
        }
        let key = self.signing.as_ref().and_then(|(k, _)| *k);
        match (key, m.get("signature")) {
            (Some(key), Some(sig)) => {
                let ok = parse_signature(sig)
                    .is_some_and(|s| key.verify(&signed_message(&head, records, final_), &s));
                if !ok {
                    self.fail(format!(
                        "the {name} signature over records 1..{records} does not verify with {key}"
                    ));
                    return;
                }
            }
            (Some(_), None) => {
                self.fail(format!(
                    "the {name} record of a signed file has no signature"
                ));
                return;
            }
            (None, Some(_)) => {
                self.fail(format!(
                    "the {name} record of an unsigned file has a signature"
                ));
                return;
            }
            (None, None) => {}
        }
        if self.invalid.is_none() {
            self.good_records = records;
            self.first_unchecked = None;
        }
        self.checkpoints += 1;
        if final_ {
            if self.final_head.is_some() {
                self.fail("a second same.signature record".into());
            }
            self.final_head = Some(head);
        }
    }

    fn finish(self) -> (SignatureState, Option<ChainLink>, Option<Head>) {
        let link = self.signing.as_ref().and_then(|(_, l)| l.clone());
        let records = self.chain.records();
        if let Some((reason, first_bad)) = self.invalid {
            return (SignatureState::Invalid { reason, first_bad }, link, None);
        }
        let state = match (self.signing.as_ref().map(|(k, _)| *k), self.final_head) {
            (None, _) => SignatureState::Unsigned {
                reason: "no same.signing record: recorded before recordings were signed, or stripped".into(),
                records,
            },
            (Some(None), Some(_)) => SignatureState::Unsigned {
                reason: crate::writer::UNSIGNED_REASON.into(),
                records,
            },
            (Some(None), None) => SignatureState::Unsigned {
                reason: format!(
                    "{}; no final same.signature: chain checked through record {}",
                    crate::writer::UNSIGNED_REASON,
                    self.good_records
                ),
                records,
            },
            (Some(Some(key)), Some(_)) if self.recovered.is_none() => SignatureState::Signed {
                key,
                records,
                checkpoints: self.checkpoints,
            },
            (Some(Some(key)), _) if self.recovered.is_some() => SignatureState::SignedPrefix {
                key,
                signed_records: self.good_records,
                records,
                reason: "the tail was rebuilt by `same recover` from a cut file".into(),
            },
            (Some(Some(_)), _) => SignatureState::Invalid {
                reason: "a signed recording without its final same.signature record (nor a same.recovered one)".into(),
                first_bad: self.first_unchecked,
            },
        };
        (state, link, self.final_head)
    }
}

/// The integrity verdict on one file, in order of precedence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Structure and CRCs hold, the chain and any signature hold, and (when trusted keys were
    /// given) a trusted key signed the whole file.
    Pass,
    /// A CRC or the structure fails, or the file is cut off.
    Corrupt,
    /// The chain or a signature does not hold, or a file of the session is missing.
    SignatureInvalid,
    /// Not signed by a trusted key (only when trusted keys were given).
    Untrusted,
}

/// Everything [`check_file`] found about one file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Check {
    pub file: PathBuf,
    pub outcome: Result<Verified, Corruption>,
    /// The session links back to the first file, for a file that is not corrupt.
    pub links: Option<LinkState>,
    pub trust: Trust,
}

/// Verifies a file's structure, CRCs, chain and signature, follows its session links, and
/// checks its signer against `trusted` (none: not asked).
pub fn check_file(path: &Path, trusted: &[PublicKey]) -> Result<Check, FileError> {
    let outcome = match verify_file(path) {
        Ok(v) => Ok(v),
        Err(FileError::Corrupt { corruption, .. }) => Err(corruption),
        Err(e) => return Err(e),
    };
    let links = match &outcome {
        Ok(Verified {
            link: Some(link),
            signature,
            ..
        }) if !signature.is_invalid() => Some(verify_links(path, link)),
        _ => None,
    };
    let trust = match &outcome {
        Ok(v) => v.signature.trust(trusted),
        Err(c) if !trusted.is_empty() => Trust::Untrusted(c.to_string()),
        Err(_) => Trust::NotAsked,
    };
    Ok(Check {
        file: path.to_path_buf(),
        outcome,
        links,
        trust,
    })
}

impl Check {
    pub fn verdict(&self) -> Verdict {
        let Ok(v) = &self.outcome else {
            return Verdict::Corrupt;
        };
        if v.signature.is_invalid() || matches!(self.links, Some(LinkState::Broken { .. })) {
            return Verdict::SignatureInvalid;
        }
        if matches!(self.trust, Trust::Untrusted(_)) {
            return Verdict::Untrusted;
        }
        Verdict::Pass
    }

    /// The findings as lines for people: CRCs, signature, session, trust.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        match &self.outcome {
            Err(c) => out.push(format!("CORRUPT: {c}")),
            Ok(v) => {
                out.push(format!(
                    "integrity: structure and CRCs intact ({} chunks)",
                    v.chunks
                ));
                out.push(format!("signature: {}", v.signature.describe()));
            }
        }
        match &self.links {
            Some(LinkState::Complete { files }) => out.push(format!(
                "session chain: intact back to the session's first file ({files} file{})",
                if *files == 1 { "" } else { "s" }
            )),
            Some(LinkState::Unknown { reason }) => {
                out.push(format!("session chain: not checked: {reason}"))
            }
            Some(LinkState::Broken { reason }) => {
                out.push(format!("session chain: BROKEN: {reason}"))
            }
            None => {}
        }
        match &self.trust {
            Trust::NotAsked => {}
            Trust::Trusted => out.push("trust: signed by a trusted key".into()),
            Trust::Untrusted(why) => out.push(format!("trust: NOT TRUSTED: {why}")),
        }
        out
    }

    /// The findings as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        let verdict = match self.verdict() {
            Verdict::Pass => "pass",
            Verdict::Corrupt => "corrupt",
            Verdict::SignatureInvalid => "signature_invalid",
            Verdict::Untrusted => "untrusted",
        };
        let signature = match &self.outcome {
            Ok(v) => signature_json(&v.signature),
            Err(_) => serde_json::Value::Null,
        };
        let links = match &self.links {
            Some(LinkState::Complete { files }) => {
                serde_json::json!({"state": "complete", "files": files})
            }
            Some(LinkState::Unknown { reason }) => {
                serde_json::json!({"state": "unknown", "reason": reason})
            }
            Some(LinkState::Broken { reason }) => {
                serde_json::json!({"state": "broken", "reason": reason})
            }
            None => serde_json::Value::Null,
        };
        let trust = match &self.trust {
            Trust::NotAsked => serde_json::json!({"state": "not_asked"}),
            Trust::Trusted => serde_json::json!({"state": "trusted"}),
            Trust::Untrusted(why) => serde_json::json!({"state": "untrusted", "reason": why}),
        };
        serde_json::json!({
            "file": self.file.display().to_string(),
            "verdict": verdict,
            "corruption": self.outcome.as_ref().err().map(|c| c.to_string()),
            "chunks": self.outcome.as_ref().ok().map(|v| v.chunks),
            "signature": signature,
            "session_chain": links,
            "trust": trust,
        })
    }
}

fn signature_json(s: &SignatureState) -> serde_json::Value {
    let place = |p: &Option<RecordPlace>| {
        p.map(|p| serde_json::json!({"record": p.record, "chunk": p.chunk, "offset": p.offset}))
    };
    match s {
        SignatureState::Signed {
            key,
            records,
            checkpoints,
        } => serde_json::json!({
            "state": "signed", "public_key": key.to_hex(), "fingerprint": key.fingerprint(),
            "records": records, "checkpoints": checkpoints,
        }),
        SignatureState::SignedPrefix {
            key,
            signed_records,
            records,
            reason,
        } => serde_json::json!({
            "state": "signed_prefix", "public_key": key.to_hex(), "fingerprint": key.fingerprint(),
            "signed_records": signed_records, "records": records, "reason": reason,
        }),
        SignatureState::Unsigned { reason, records } => {
            serde_json::json!({"state": "unsigned", "reason": reason, "records": records})
        }
        SignatureState::Invalid { reason, first_bad } => serde_json::json!({
            "state": "invalid", "reason": reason, "first_bad": place(first_bad),
            "description": s.describe(),
        }),
    }
}
