//! The hash chain of a recording (`same-chain-v1`) and the metadata records that carry it.
//!
//! A running SHA-256 over every schema, channel, message, attachment and metadata record of
//! the file, in the order the records appear in the data section (records inside a chunk in
//! their order in the decompressed chunk). The chain is over each record's *logical*
//! content, not its MCAP bytes, so it survives re-chunking (`same recover`) and can be
//! recomputed by any reader that streams the data section.
//!
//! ```text
//! h_0 = SHA-256("same-chain-v1")
//! h_i = SHA-256(h_{i-1} || opcode_i || fields_i)          i = 1..n, 32-byte digests
//! ```
//!
//! `opcode` is the record's MCAP opcode (one byte); the fields are, in this order
//! (integers little-endian; `str` = u32 length + UTF-8 bytes; `bytes` = u64 length + the
//! 32-byte SHA-256 of the bytes, so that a large payload's digest can be computed beside the
//! writer's compression; `map` = u32 count + (key `str`, value `str`) pairs in ascending byte
//! order of the keys):
//!
//! | record | opcode | fields |
//! |---|---|---|
//! | schema | `0x03` | id u16, name str, encoding str, data bytes |
//! | channel | `0x04` | id u16, schema_id u16, topic str, message_encoding str, metadata map |
//! | message | `0x05` | channel_id u16, sequence u32, log_time u64, publish_time u64, data bytes |
//! | attachment | `0x09` | log_time u64, create_time u64, name str, media_type str, data bytes |
//! | metadata | `0x0C` | name str, metadata map |
//!
//! The records that carry the chain are left out of it: `same.checkpoint`,
//! `same.signature` and `same.recovered` metadata records (see below). Header, footer,
//! chunk framing, message indexes and the summary are not in the chain: the MCAP CRCs cover
//! them (see [`crate::integrity`]).
//!
//! # Records
//! - `same.signing` (in the chain, written first): `chain` = `same-chain-v1`; `state` =
//!   `signed` or `unsigned`; when signed `algorithm` = `ed25519`, `public_key` (64 hex) and
//!   `fingerprint`; when unsigned `reason`; and the file's place in its session: `session`,
//!   `file_index` (the rotation sequence, from 0) and `prev_head` (the final head of the
//!   session's previous file as 64 hex, `none` for its first file, `unknown` when the
//!   recorder did not know it).
//! - `same.checkpoint` (not in the chain), written whenever about a chunk's worth of data has
//!   been hashed and at every flush: `chain`, `records` (n, the records hashed so far, decimal),
//!   `head` (h_n, 64 hex) and, when signed, `signature`: the Ed25519 signature (128 hex) of
//!   [`signed_message`]`(h_n, n, false)`.
//! - `same.signature` (not in the chain), written once when the file is closed: the same keys,
//!   signing [`signed_message`]`(h_n, n, true)`.
//! - `same.recovered` (not in the chain), written by `same recover` at the end of a file it
//!   rebuilt: `records` (hashed records kept), `head` (their head), `signed_records` (the
//!   records the last checkpoint that matched covers: the signed prefix) and `reason`.

use std::collections::BTreeMap;

use mcap::records::{Record, op};
use sha2::{Digest, Sha256};

/// The chain's version and domain.
pub const CHAIN_VERSION: &str = "same-chain-v1";
/// The metadata record that opens the chain: key, session link, state.
pub const SIGNING_RECORD: &str = "same.signing";
/// An intermediate head, signed when the recorder has a key.
pub const CHECKPOINT_RECORD: &str = "same.checkpoint";
/// The final head, written when the file is closed.
pub const SIGNATURE_RECORD: &str = "same.signature";
/// Written by `same recover`: where the signed prefix ends.
pub const RECOVERED_RECORD: &str = "same.recovered";

/// A chain head: a SHA-256 digest.
pub type Head = [u8; 32];

/// Whether a metadata record of this name carries the chain (and is left out of it).
pub fn is_chain_carrier(name: &str) -> bool {
    matches!(
        name,
        CHECKPOINT_RECORD | SIGNATURE_RECORD | RECOVERED_RECORD
    )
}

/// The bytes an Ed25519 signature of a checkpoint (`final_ = false`) or of the final head
/// (`final_ = true`) is over: `"same-chain-v1 signature"` (23 bytes) || head (32) ||
/// records (u64 LE) || `final_` (one byte, 0 or 1).
pub fn signed_message(head: &Head, records: u64, final_: bool) -> Vec<u8> {
    let mut m = Vec::with_capacity(23 + 32 + 8 + 1);
    m.extend_from_slice(CHAIN_VERSION.as_bytes());
    m.extend_from_slice(b" signature");
    m.extend_from_slice(head);
    m.extend_from_slice(&records.to_le_bytes());
    m.push(u8::from(final_));
    m
}

/// One record's content as the chain hashes it.
#[derive(Debug, Clone, Copy)]
pub enum ChainRecord<'a> {
    Schema {
        id: u16,
        name: &'a str,
        encoding: &'a str,
        data: &'a [u8],
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
        message_encoding: &'a str,
        metadata: &'a BTreeMap<String, String>,
    },
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &'a [u8],
    },
    Attachment {
        log_time: u64,
        create_time: u64,
        name: &'a str,
        media_type: &'a str,
        data: &'a [u8],
    },
    Metadata {
        name: &'a str,
        metadata: &'a BTreeMap<String, String>,
    },
}

impl<'a> ChainRecord<'a> {
    /// The chained content of an MCAP record; `None` for a record the chain leaves out
    /// (framing, indexes, summary, and the chain's own carrier records).
    pub fn of(record: &'a Record<'_>) -> Option<Self> {
        Some(match record {
            Record::Schema { header, data } => ChainRecord::Schema {
                id: header.id,
                name: &header.name,
                encoding: &header.encoding,
                data,
            },
            Record::Channel(c) => ChainRecord::Channel {
                id: c.id,
                schema_id: c.schema_id,
                topic: &c.topic,
                message_encoding: &c.message_encoding,
                metadata: &c.metadata,
            },
            Record::Message { header, data } => ChainRecord::Message {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data,
            },
            Record::Attachment { header, data, .. } => ChainRecord::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: &header.name,
                media_type: &header.media_type,
                data,
            },
            Record::Metadata(m) if !is_chain_carrier(&m.name) => ChainRecord::Metadata {
                name: &m.name,
                metadata: &m.metadata,
            },
            _ => return None,
        })
    }
}

/// The running chain: its head and how many records it covers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HashChain {
    head: Head,
    records: u64,
}

impl Default for HashChain {
    fn default() -> Self {
        Self::new()
    }
}

impl HashChain {
    /// The empty chain: `h_0`.
    pub fn new() -> Self {
        Self {
            head: Sha256::digest(CHAIN_VERSION.as_bytes()).into(),
            records: 0,
        }
    }

    /// Extends the chain by one record.
    pub fn push(&mut self, record: &ChainRecord<'_>) {
        self.push_with_digest(record, None);
    }

    /// Extends the chain by one record whose data's SHA-256 ([`data_digest`]) is already
    /// known (`None`: computed here).
    pub fn push_with_digest(&mut self, record: &ChainRecord<'_>, digest: Option<[u8; 32]>) {
        let put_bytes = |h: &mut Sha256, b: &[u8]| {
            h.update((b.len() as u64).to_le_bytes());
            h.update(digest.unwrap_or_else(|| data_digest(b)));
        };
        let mut h = Sha256::new();
        h.update(self.head);
        match *record {
            ChainRecord::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                h.update([op::SCHEMA]);
                h.update(id.to_le_bytes());
                put_str(&mut h, name);
                put_str(&mut h, encoding);
                put_bytes(&mut h, data);
            }
            ChainRecord::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
                metadata,
            } => {
                h.update([op::CHANNEL]);
                h.update(id.to_le_bytes());
                h.update(schema_id.to_le_bytes());
                put_str(&mut h, topic);
                put_str(&mut h, message_encoding);
                put_map(&mut h, metadata);
            }
            ChainRecord::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data,
            } => {
                h.update([op::MESSAGE]);
                h.update(channel_id.to_le_bytes());
                h.update(sequence.to_le_bytes());
                h.update(log_time.to_le_bytes());
                h.update(publish_time.to_le_bytes());
                put_bytes(&mut h, data);
            }
            ChainRecord::Attachment {
                log_time,
                create_time,
                name,
                media_type,
                data,
            } => {
                h.update([op::ATTACHMENT]);
                h.update(log_time.to_le_bytes());
                h.update(create_time.to_le_bytes());
                put_str(&mut h, name);
                put_str(&mut h, media_type);
                put_bytes(&mut h, data);
            }
            ChainRecord::Metadata { name, metadata } => {
                h.update([op::METADATA]);
                put_str(&mut h, name);
                put_map(&mut h, metadata);
            }
        }
        self.head = h.finalize().into();
        self.records += 1;
    }

    /// The head after the records pushed so far.
    pub fn head(&self) -> Head {
        self.head
    }

    /// How many records have been pushed.
    pub fn records(&self) -> u64 {
        self.records
    }
}

fn put_str(h: &mut Sha256, s: &str) {
    // Strings of MCAP records are u32-length-prefixed, so their length fits.
    h.update((s.len() as u32).to_le_bytes());
    h.update(s.as_bytes());
}

/// The SHA-256 of a record's data, as the chain takes it.
pub fn data_digest(data: &[u8]) -> [u8; 32] {
    Sha256::digest(data).into()
}

fn put_map(h: &mut Sha256, m: &BTreeMap<String, String>) {
    h.update((m.len() as u32).to_le_bytes());
    for (k, v) in m {
        put_str(h, k);
        put_str(h, v);
    }
}

/// Where a file stands in its session's sequence of files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChainLink {
    /// The session id (`_` for files without one).
    pub session: String,
    /// The rotation sequence of the file, from 0.
    pub file_index: u32,
    pub prev: PrevHead,
}

impl Default for ChainLink {
    fn default() -> Self {
        Self {
            session: same_schemas::ids::NOT_APPLICABLE.to_owned(),
            file_index: 0,
            prev: PrevHead::None,
        }
    }
}

impl ChainLink {
    /// The link a `same.signing` record's keys give; `None` when one is missing or bad.
    pub fn from_signing_record(m: &BTreeMap<String, String>) -> Option<Self> {
        Some(ChainLink {
            session: m.get("session")?.clone(),
            file_index: m.get("file_index")?.parse().ok()?,
            prev: PrevHead::parse(m.get("prev_head")?)?,
        })
    }
}

/// The first 16 hex digits of a head, for messages.
pub(crate) fn short_hex(h: &Head) -> String {
    hex::encode(&h[..8])
}

/// The final head of the session's previous file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrevHead {
    /// The session's first file.
    None,
    Known(Head),
    /// The writer did not know it (for example after a recorder restart).
    Unknown,
}

impl PrevHead {
    /// As written in `same.signing`'s `prev_head`.
    pub fn to_text(&self) -> String {
        match self {
            PrevHead::None => "none".into(),
            PrevHead::Known(h) => hex::encode(h),
            PrevHead::Unknown => "unknown".into(),
        }
    }

    /// Parses `same.signing`'s `prev_head`.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "none" => Some(PrevHead::None),
            "unknown" => Some(PrevHead::Unknown),
            h => parse_head(h).map(PrevHead::Known),
        }
    }
}

/// A head from 64 hex digits.
pub fn parse_head(text: &str) -> Option<Head> {
    hex::decode(text).ok()?.try_into().ok()
}

/// A signature from 128 hex digits.
pub fn parse_signature(text: &str) -> Option<[u8; 64]> {
    hex::decode(text).ok()?.try_into().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_depends_on_every_field_and_the_order() {
        let meta = BTreeMap::from([("a".to_owned(), "1".to_owned())]);
        let m1 = ChainRecord::Message {
            channel_id: 1,
            sequence: 0,
            log_time: 5,
            publish_time: 4,
            data: b"x",
        };
        let md = ChainRecord::Metadata {
            name: "n",
            metadata: &meta,
        };
        let mut a = HashChain::new();
        a.push(&m1);
        a.push(&md);
        let mut b = HashChain::new();
        b.push(&md);
        b.push(&m1);
        assert_ne!(a.head(), b.head());
        let mut c = HashChain::new();
        c.push(&ChainRecord::Message {
            channel_id: 1,
            sequence: 0,
            log_time: 5,
            publish_time: 5,
            data: b"x",
        });
        c.push(&md);
        assert_ne!(a.head(), c.head());
        assert_eq!(a.records(), 2);
        assert_eq!(signed_message(&a.head(), 2, true).len(), 64);
    }
}
