//! [`RecordingWriter`]: SAMe messages into one MCAP file.
//!
//! One channel per (key expression, message kind): topic = the Zenoh key, `json` messages,
//! schema `same.<TypeName>` in `jsonschema`. Payloads that do not decode go to a schema-less
//! `json` channel of their key (metadata `same.undecoded = true`), byte for byte. Chunks are
//! zstd-compressed and written whole (the writer never seeks back into the file), so a file
//! cut off mid-write keeps every completed chunk (see [`crate::recover::recover`]).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use same_schemas::{AnyMessage, DecodeError, KeyError, MessageKey, MessageKind, ValidationError};

use crate::attachment::{self, MAX_ASSET_BYTES};
use crate::channel::{ChannelKind, MESSAGE_ENCODING, SCHEMA_ENCODING, UNDECODED_METADATA_KEY};
use crate::foxglove::FoxgloveSchema;
use crate::metadata::{MetadataError, RecordingMetadata};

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

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording on `sink` and writes its metadata records.
    pub fn new(
        sink: W,
        metadata: &RecordingMetadata,
        options: WriterOptions,
    ) -> Result<Self, WriteError> {
        metadata.validate()?;
        let mcap = mcap_options(&options).create(sink)?;
        let mut writer = Self {
            mcap,
            channels: BTreeMap::new(),
            sequences: BTreeMap::new(),
            attached: BTreeSet::new(),
            stats: WriteStats::default(),
        };
        for record in metadata.to_records() {
            writer.mcap.write_metadata(&record)?;
        }
        Ok(writer)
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
        self.put_message(key, message, &payload, log_time_ns)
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
        let decoded = MessageKey::parse(key_expr)
            .map_err(Undecoded::from)
            .and_then(|key| {
                same_schemas::decode_for_key::<AnyMessage>(&key, payload)
                    .map(|m| (key, m))
                    .map_err(Undecoded::from)
            });
        match decoded {
            Ok((key, message)) => {
                self.put_message(&key, &message, payload, log_time_ns)?;
                Ok(Received::Message(Box::new(message)))
            }
            Err(why) => {
                self.write_undecoded(key_expr, payload, log_time_ns)?;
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
        let channel = self.channel(key_expr, ChannelKind::Undecoded, || None)?;
        let publish = peek_publish_time(payload).unwrap_or(log_time_ns);
        self.put(channel, payload, log_time_ns, publish)?;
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
        self.put(channel, &payload, log_time_ns, log_time_ns)?;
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
        self.mcap.flush()?;
        Ok(())
    }

    /// What has been written so far.
    pub fn stats(&self) -> WriteStats {
        self.stats
    }

    /// Writes the summary, indexes and footer, flushes, and hands back the sink.
    pub fn finish(mut self) -> Result<W, WriteError> {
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
        )?;
        self.stats.messages += 1;
        Ok(())
    }

    fn attach(
        &mut self,
        name: String,
        media_type: &str,
        bytes: &[u8],
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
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
    ) -> Result<(), WriteError> {
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time,
            publish_time,
        };
        *sequence = sequence.wrapping_add(1);
        self.mcap.write_to_known_channel(&header, data)?;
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
            Some((name, text)) => self
                .mcap
                .add_schema(&name, SCHEMA_ENCODING, text.as_bytes())?,
            None => 0,
        };
        let mut metadata = BTreeMap::new();
        if slot.1 == ChannelKind::Undecoded {
            metadata.insert(UNDECODED_METADATA_KEY.to_owned(), "true".to_owned());
        }
        let id = self
            .mcap
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)?;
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
