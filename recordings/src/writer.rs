//! [`RecordingWriter`]: SAMe messages into one MCAP file.
//!
//! One channel per (key expression, message kind): topic = the Zenoh key, `json` messages,
//! schema `same.<TypeName>` in `jsonschema`. Payloads that do not decode go to a schema-less
//! `json` channel of their key (metadata `same.undecoded = true`), byte for byte. Chunks are
//! zstd-compressed and written whole (the writer never seeks back into the file), so a file
//! cut off mid-write keeps every completed chunk (see [`crate::recover::recover`]).
//!
//! Every record the writer hands to MCAP also extends the file's hash chain
//! ([`crate::hashchain`]): a `same.signing` record first (the key, or why there is none), a
//! `same.checkpoint` after about a chunk's worth of data and at every [`RecordingWriter::flush`],
//! and a `same.signature` when the file is finished; signed with Ed25519 when the writer has a
//! [`RecorderKey`].

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use same_schemas::{AnyMessage, DecodeError, KeyError, MessageKey, MessageKind, ValidationError};

use crate::attachment::{self, MAX_ASSET_BYTES};
use crate::channel::{ChannelKind, MESSAGE_ENCODING, SCHEMA_ENCODING, UNDECODED_METADATA_KEY};
use crate::foxglove::FoxgloveSchema;
use crate::hashchain::{
    CHAIN_VERSION, CHECKPOINT_RECORD, ChainLink, ChainRecord, HashChain, Head, SIGNATURE_RECORD,
    SIGNING_RECORD, data_digest, signed_message,
};
use crate::metadata::{MetadataError, RecordingMetadata};
use crate::signing::RecorderKey;

/// Tuning of a recording file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriterOptions {
    /// Target uncompressed size of a chunk, bytes: a crash loses at most the chunk in progress.
    pub chunk_size_bytes: u64,
    /// zstd compression level; 0 is zstd's default.
    pub compression_level: u32,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size_bytes: 1024 * 1024,
            compression_level: 0,
        }
    }
}

/// How a file is signed and where it stands in its session.
#[derive(Debug, Clone, Default)]
pub struct Signing {
    /// The recorder's key; `None`: the file is unsigned (and says so in `same.signing`).
    pub key: Option<RecorderKey>,
    pub link: ChainLink,
}

/// Why an unsigned file is unsigned, as `same.signing` says.
pub const UNSIGNED_REASON: &str = "the recorder was given no signing key";

/// Payloads at least this large (bytes) have their chain digest computed on a second thread
/// while MCAP compresses them (a thread costs tens of microseconds; SHA-256 of 64 KiB about as
/// much).
const PARALLEL_DIGEST_BYTES: usize = 64 * 1024;

/// The SHA-256 of a payload, being computed on a second thread.
type PendingDigest<'scope> = std::thread::ScopedJoinHandle<'scope, [u8; 32]>;

/// The MCAP header's library field.
pub const LIBRARY: &str = concat!("same-recordings/", env!("CARGO_PKG_VERSION"));

/// Why a write failed.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("cannot create recording `{path}`: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    #[error("invalid recording metadata: {0}")]
    Metadata(#[from] MetadataError),
    #[error("message of kind `{message}` cannot go on key `{key}` (kind `{key_kind}`)")]
    KindMismatch {
        key: String,
        key_kind: MessageKind,
        message: MessageKind,
    },
    #[error("message does not encode: {0}")]
    Encode(#[from] ValidationError),
    #[error("cannot serialize `{schema}` message: {source}")]
    Serialize {
        schema: &'static str,
        source: serde_json::Error,
    },
    #[error("attachment file name `{0}` must be 1-255 bytes without `/`")]
    BadFileName(String),
    #[error("asset `{name}` is {len} bytes, more than the {max} bytes stored as attachments")]
    AssetTooLarge {
        name: String,
        len: usize,
        max: usize,
    },
    #[error("MCAP write failed: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("I/O error finishing the recording: {0}")]
    Io(#[from] std::io::Error),
}

/// Why a received payload went to an undecoded channel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Undecoded {
    #[error(transparent)]
    Key(#[from] KeyError),
    #[error(transparent)]
    Payload(#[from] DecodeError),
}

/// Where [`RecordingWriter::write_received`] put a payload.
#[derive(Debug, Clone, PartialEq)]
pub enum Received {
    /// On the typed channel of its key and kind, with the message it decoded to (so that the
    /// caller need not decode it again).
    Message(Box<AnyMessage>),
    /// On its key's undecoded channel, and why. The caller publishes the matching
    /// `ErrorReport`.
    Undecoded(Undecoded),
}

impl Received {
    /// The kind of the decoded message; `None` for an undecoded payload.
    pub fn kind(&self) -> Option<MessageKind> {
        match self {
            Received::Message(m) => Some(m.kind()),
            Received::Undecoded(_) => None,
        }
    }
}

/// Counts of what has been written so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriteStats {
    /// Messages on typed channels.
    pub messages: u64,
    /// Payloads on undecoded channels.
    pub undecoded: u64,
    /// Messages on other (Foxglove) channels.
    pub other: u64,
    /// Attachments stored.
    pub attachments: u64,
}

/// Writes one MCAP recording. Call [`Self::finish`]: a writer dropped without it still
/// writes the summary, but any error doing so is lost.
pub struct RecordingWriter<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    channels: BTreeMap<(String, ChannelKind), u16>,
    sequences: BTreeMap<u16, u32>,
    attached: BTreeSet<String>,
    stats: WriteStats,
    chain: HashChain,
    key: Option<RecorderKey>,
    /// Schema and channel ids whose records are in the chain (MCAP writes each once).
    chained_schemas: BTreeSet<u16>,
    chained_channels: BTreeSet<u16>,
    /// Data bytes hashed since the last checkpoint, and the records it covered.
    since_checkpoint: u64,
    checkpointed_records: u64,
    checkpoint_every: u64,
}

impl<W: Write + Seek> std::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("channels", &self.channels.len())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates (or truncates) a recording file.
    pub fn create(
        path: impl AsRef<Path>,
        metadata: &RecordingMetadata,
        options: WriterOptions,
    ) -> Result<Self, WriteError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|source| WriteError::Create {
            path: path.display().to_string(),
            source,
        })?;
        Self::new(BufWriter::new(file), metadata, options)
    }
}

/// The `same.signing` record of a file.
fn signing_record(signing: &Signing) -> mcap::records::Metadata {
    let mut m = BTreeMap::from([
        ("chain".to_owned(), CHAIN_VERSION.to_owned()),
        ("session".to_owned(), signing.link.session.clone()),
        ("file_index".to_owned(), signing.link.file_index.to_string()),
        ("prev_head".to_owned(), signing.link.prev.to_text()),
    ]);
    match &signing.key {
        Some(key) => {
            let public = key.public();
            m.insert("state".into(), "signed".into());
            m.insert("algorithm".into(), "ed25519".into());
            m.insert("public_key".into(), public.to_hex());
            m.insert("fingerprint".into(), public.fingerprint());
        }
        None => {
            m.insert("state".into(), "unsigned".into());
            m.insert("reason".into(), UNSIGNED_REASON.into());
        }
    }
    mcap::records::Metadata {
        name: SIGNING_RECORD.to_owned(),
        metadata: m,
    }
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts an unsigned recording on `sink`, the first of its session, and writes its
    /// metadata records.
    pub fn new(
        sink: W,
        metadata: &RecordingMetadata,
        options: WriterOptions,
    ) -> Result<Self, WriteError> {
        Self::with_signing(sink, metadata, options, Signing::default())
    }

    /// Starts a recording on `sink`, signed with `signing.key` when there is one, and writes
    /// its `same.signing` and metadata records.
    pub fn with_signing(
        sink: W,
        metadata: &RecordingMetadata,
        options: WriterOptions,
        signing: Signing,
    ) -> Result<Self, WriteError> {
        metadata.validate()?;
        let mcap = mcap_options(&options).create(sink)?;
        let mut writer = Self {
            mcap,
            channels: BTreeMap::new(),
            sequences: BTreeMap::new(),
            attached: BTreeSet::new(),
            stats: WriteStats::default(),
            chain: HashChain::new(),
            key: None,
            chained_schemas: BTreeSet::new(),
            chained_channels: BTreeSet::new(),
            since_checkpoint: 0,
            checkpointed_records: 0,
            checkpoint_every: options.chunk_size_bytes.max(1),
        };
        writer.write_metadata(&signing_record(&signing))?;
        writer.key = signing.key;
        for record in metadata.to_records() {
            writer.write_metadata(&record)?;
        }
        Ok(writer)
    }

    /// The chain head after every record written so far (what the file's `same.signature`
    /// will hold if nothing else is written).
    pub fn chain_head(&self) -> Head {
        self.chain.head()
    }

    /// Whether the file is signed.
    pub fn signed(&self) -> bool {
        self.key.is_some()
    }

    /// Records a decoded message on its key. Publish time is the envelope's
    /// `publish_time_ns`; `log_time_ns` is the receive time (or the Zenoh timestamp), ns
    /// since the Unix epoch.
    pub fn write(
        &mut self,
        key: &MessageKey,
        message: &AnyMessage,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        if message.kind() != key.kind {
            return Err(WriteError::KindMismatch {
                key: key.to_string(),
                key_kind: key.kind,
                message: message.kind(),
            });
        }
        let payload = message.encode()?;
        self.put_message(key, message, &payload, log_time_ns, None)
    }

    /// Records a payload as received from Zenoh: on its typed channel when the key parses and
    /// the payload decodes as a valid message of the key's kind and route (the bytes are kept
    /// exactly as received), otherwise on the key's undecoded channel, with the reason.
    pub fn write_received(
        &mut self,
        key_expr: &str,
        payload: &[u8],
        log_time_ns: u64,
    ) -> Result<Received, WriteError> {
        if payload.len() < PARALLEL_DIGEST_BYTES {
            return self.receive(key_expr, payload, log_time_ns, None);
        }
        // A large payload's SHA-256 (for the chain) is computed on a second thread while the
        // payload is decoded, validated and compressed.
        std::thread::scope(|s| {
            let digest = s.spawn(|| data_digest(payload));
            self.receive(key_expr, payload, log_time_ns, Some(digest))
        })
    }

    fn receive(
        &mut self,
        key_expr: &str,
        payload: &[u8],
        log_time_ns: u64,
        digest: Option<PendingDigest<'_>>,
    ) -> Result<Received, WriteError> {
        let decoded = MessageKey::parse(key_expr)
            .map_err(Undecoded::from)
            .and_then(|key| {
                same_schemas::decode_for_key::<AnyMessage>(&key, payload)
                    .map(|m| (key, m))
                    .map_err(Undecoded::from)
            });
        match decoded {
            Ok((key, message)) => {
                self.put_message(&key, &message, payload, log_time_ns, digest)?;
                Ok(Received::Message(Box::new(message)))
            }
            Err(why) => {
                self.undecoded(key_expr, payload, log_time_ns, digest)?;
                Ok(Received::Undecoded(why))
            }
        }
    }

    /// Records a payload byte for byte on the key's schema-less undecoded channel. Publish
    /// time is the payload's `envelope.publish_time_ns` when it can be read, else `log_time_ns`.
    pub fn write_undecoded(
        &mut self,
        key_expr: &str,
        payload: &[u8],
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        self.undecoded(key_expr, payload, log_time_ns, None)
    }

    fn undecoded(
        &mut self,
        key_expr: &str,
        payload: &[u8],
        log_time_ns: u64,
        digest: Option<PendingDigest<'_>>,
    ) -> Result<(), WriteError> {
        let channel = self.channel(key_expr, ChannelKind::Undecoded, || None)?;
        let publish = peek_publish_time(payload).unwrap_or(log_time_ns);
        self.put(channel, payload, log_time_ns, publish, digest)?;
        self.stats.undecoded += 1;
        Ok(())
    }

    /// Records a Foxglove message (scene, transform) on `topic`; publish time = log time.
    pub fn write_foxglove<T: FoxgloveSchema>(
        &mut self,
        topic: &str,
        message: &T,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        let payload = serde_json::to_vec(message).map_err(|source| WriteError::Serialize {
            schema: T::NAME,
            source,
        })?;
        let channel = self.channel(topic, ChannelKind::Other(T::NAME.to_owned()), || {
            Some((T::NAME.to_owned(), T::schema_text()))
        })?;
        self.put(channel, &payload, log_time_ns, log_time_ns, None)?;
        self.stats.other += 1;
        Ok(())
    }

    /// Attaches the configuration file as `config/<file_name>`.
    pub fn attach_config(
        &mut self,
        file_name: &str,
        media_type: &str,
        bytes: &[u8],
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        if !attachment::valid_file_name(file_name) {
            return Err(WriteError::BadFileName(file_name.to_owned()));
        }
        self.attach(
            attachment::config_name(file_name),
            media_type,
            bytes,
            log_time_ns,
        )
    }

    /// Attaches a small asset as `assets/<sha256>/<file_name>` and returns its SHA-256
    /// (lowercase hex). The same bytes are stored once, whatever the file name.
    pub fn attach_asset(
        &mut self,
        file_name: &str,
        media_type: &str,
        bytes: &[u8],
        log_time_ns: u64,
    ) -> Result<String, WriteError> {
        if !attachment::valid_file_name(file_name) {
            return Err(WriteError::BadFileName(file_name.to_owned()));
        }
        if bytes.len() > MAX_ASSET_BYTES {
            return Err(WriteError::AssetTooLarge {
                name: file_name.to_owned(),
                len: bytes.len(),
                max: MAX_ASSET_BYTES,
            });
        }
        let sha256 = attachment::sha256_hex(bytes);
        if self.attached.insert(sha256.clone()) {
            self.attach(
                attachment::asset_name(&sha256, file_name),
                media_type,
                bytes,
                log_time_ns,
            )?;
        }
        Ok(sha256)
    }

    /// Closes the chunk in progress and flushes it to the sink, so that a crash after this
    /// point loses nothing written before it.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        if self.chain.records() > self.checkpointed_records {
            self.checkpoint(CHECKPOINT_RECORD)?;
        }
        self.mcap.flush()?;
        Ok(())
    }

    /// What has been written so far.
    pub fn stats(&self) -> WriteStats {
        self.stats
    }

    /// Writes the summary, indexes and footer, flushes, and hands back the sink.
    pub fn finish(mut self) -> Result<W, WriteError> {
        self.checkpoint(SIGNATURE_RECORD)?;
        self.mcap.finish()?;
        let mut sink = self.mcap.into_inner();
        sink.flush()?;
        Ok(sink)
    }

    fn put_message(
        &mut self,
        key: &MessageKey,
        message: &AnyMessage,
        payload: &[u8],
        log_time_ns: u64,
        digest: Option<PendingDigest<'_>>,
    ) -> Result<(), WriteError> {
        let kind = key.kind;
        let channel = self.channel(&key.to_string(), ChannelKind::Message(kind), || {
            Some((
                kind.schema_name(),
                same_schemas::schema::json_schema_text(kind),
            ))
        })?;
        self.put(
            channel,
            payload,
            log_time_ns,
            message.envelope().publish_time_ns,
            digest,
        )?;
        self.stats.messages += 1;
        Ok(())
    }

    /// Writes a checkpoint (`same.checkpoint`) or the final record (`same.signature`) of
    /// the chain so far; not itself in the chain.
    fn checkpoint(&mut self, name: &str) -> Result<(), WriteError> {
        let head = self.chain.head();
        let records = self.chain.records();
        let mut m = BTreeMap::from([
            ("chain".to_owned(), CHAIN_VERSION.to_owned()),
            ("records".to_owned(), records.to_string()),
            ("head".to_owned(), hex::encode(head)),
        ]);
        if let Some(key) = &self.key {
            let message = signed_message(&head, records, name == SIGNATURE_RECORD);
            m.insert("signature".into(), hex::encode(key.sign(&message)));
        }
        self.mcap.write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata: m,
        })?;
        self.since_checkpoint = 0;
        self.checkpointed_records = records;
        Ok(())
    }

    /// Writes a metadata record, in the chain.
    fn write_metadata(&mut self, record: &mcap::records::Metadata) -> Result<(), WriteError> {
        self.chain.push(&ChainRecord::Metadata {
            name: &record.name,
            metadata: &record.metadata,
        });
        self.mcap.write_metadata(record)?;
        Ok(())
    }

    fn attach(
        &mut self,
        name: String,
        media_type: &str,
        bytes: &[u8],
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        self.chain.push(&ChainRecord::Attachment {
            log_time: log_time_ns,
            create_time: log_time_ns,
            name: &name,
            media_type,
            data: bytes,
        });
        self.since_checkpoint += bytes.len() as u64;
        self.mcap.attach(&mcap::Attachment {
            log_time: log_time_ns,
            create_time: log_time_ns,
            name,
            media_type: media_type.to_owned(),
            data: bytes.into(),
        })?;
        self.stats.attachments += 1;
        Ok(())
    }

    fn put(
        &mut self,
        channel_id: u16,
        data: &[u8],
        log_time: u64,
        publish_time: u64,
        pending: Option<PendingDigest<'_>>,
    ) -> Result<(), WriteError> {
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time,
            publish_time,
        };
        *sequence = sequence.wrapping_add(1);
        // A large payload's SHA-256 is computed on a second thread while MCAP compresses it
        // (or already is, by the caller).
        let digest = if let Some(pending) = pending {
            self.mcap.write_to_known_channel(&header, data)?;
            pending.join().ok()
        } else if data.len() >= PARALLEL_DIGEST_BYTES {
            let mcap = &mut self.mcap;
            let (written, digest) = std::thread::scope(|s| {
                let digest = s.spawn(|| data_digest(data));
                let written = mcap.write_to_known_channel(&header, data);
                (written, digest.join())
            });
            written?;
            digest.ok()
        } else {
            self.mcap.write_to_known_channel(&header, data)?;
            None
        };
        self.chain.push_with_digest(
            &ChainRecord::Message {
                channel_id,
                sequence: header.sequence,
                log_time,
                publish_time,
                data,
            },
            digest,
        );
        self.since_checkpoint += data.len() as u64;
        if self.since_checkpoint >= self.checkpoint_every {
            self.checkpoint(CHECKPOINT_RECORD)?;
        }
        Ok(())
    }

    /// The channel of `topic` and `kind`, added on first use with the schema `schema` gives
    /// (name and text; `None` for a schema-less channel).
    fn channel(
        &mut self,
        topic: &str,
        kind: ChannelKind,
        schema: impl FnOnce() -> Option<(String, String)>,
    ) -> Result<u16, WriteError> {
        let slot = (topic.to_owned(), kind);
        if let Some(&id) = self.channels.get(&slot) {
            return Ok(id);
        }
        let schema_id = match schema() {
            Some((name, text)) => {
                let id = self
                    .mcap
                    .add_schema(&name, SCHEMA_ENCODING, text.as_bytes())?;
                // MCAP writes a schema record once per id: chain it then.
                if self.chained_schemas.insert(id) {
                    self.chain.push(&ChainRecord::Schema {
                        id,
                        name: &name,
                        encoding: SCHEMA_ENCODING,
                        data: text.as_bytes(),
                    });
                }
                id
            }
            None => 0,
        };
        let mut metadata = BTreeMap::new();
        if slot.1 == ChannelKind::Undecoded {
            metadata.insert(UNDECODED_METADATA_KEY.to_owned(), "true".to_owned());
        }
        let id = self
            .mcap
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)?;
        if self.chained_channels.insert(id) {
            self.chain.push(&ChainRecord::Channel {
                id,
                schema_id,
                topic,
                message_encoding: MESSAGE_ENCODING,
                metadata: &metadata,
            });
        }
        self.channels.insert(slot, id);
        Ok(id)
    }
}

/// The MCAP options of every file this crate writes.
pub(crate) fn mcap_options(options: &WriterOptions) -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(options.compression_level)
        // Single-threaded compression: identical inputs give identical bytes.
        .compression_threads(0)
        .chunk_size(Some(options.chunk_size_bytes))
        // Chunks are buffered and written whole: no half-patched chunk after a crash.
        .disable_seeking(true)
        .library(LIBRARY)
}

/// The `envelope.publish_time_ns` of a payload that may not decode.
fn peek_publish_time(payload: &[u8]) -> Option<u64> {
    let v: serde_json::Value = serde_json::from_slice(payload).ok()?;
    v.get("envelope")?.get("publish_time_ns")?.as_u64()
}
