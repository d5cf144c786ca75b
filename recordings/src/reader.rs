//! [`RecordingReader`]: messages, metadata, attachments and a summary of a finished recording.
//!
//! The file is read into memory whole. A file without its summary (cut off by a crash) is
//! refused with [`ReadError::NoSummary`]: run [`crate::recover::recover`] on it first.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use same_schemas::{AnyMessage, DecodeError, MessageKey, MessageKind, SessionId};

use crate::attachment::AttachmentRole;
use crate::channel::{ChannelKind, UNDECODED_METADATA_KEY};
use crate::metadata::{MetadataError, RecordingMetadata};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read recording `{path}`: {source}")]
    Open {
        path: String,
        source: std::io::Error,
    },
    #[error("not a readable MCAP recording: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("the recording has no summary section (was it cut off? run `same recover` on it)")]
    NoSummary,
    #[error(transparent)]
    Metadata(#[from] MetadataError),
}

/// One recorded message, in log-time order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    /// The channel's topic: the Zenoh key expression it was received on.
    pub topic: String,
    /// The topic parsed as a SAMe message key, when it is one.
    pub key: Option<MessageKey>,
    /// What the channel carries.
    pub channel: ChannelKind,
    /// The per-channel sequence number, from 0.
    pub sequence: u32,
    /// Receive time (or the Zenoh timestamp), ns since the Unix epoch.
    pub log_time_ns: u64,
    /// The envelope's publish time, ns since the Unix epoch.
    pub publish_time_ns: u64,
    /// The payload exactly as received.
    pub payload: Vec<u8>,
}

impl RecordedMessage {
    /// The message kind: the channel's, or for an undecoded payload its key's.
    pub fn kind(&self) -> Option<MessageKind> {
        match &self.channel {
            ChannelKind::Message(kind) => Some(*kind),
            ChannelKind::Undecoded => self.key.as_ref().map(|k| k.kind),
            ChannelKind::Other(_) => None,
        }
    }

    /// Decodes and validates the payload as its kind's message.
    pub fn decode(&self) -> Result<AnyMessage, DecodeError> {
        let kind = self.kind().ok_or_else(|| DecodeError::Malformed {
            kind: "unknown",
            field: "<root>".to_owned(),
            message: format!("topic `{}` names no SAMe message kind", self.topic),
        })?;
        AnyMessage::decode(kind, &self.payload)
    }
}

/// One attachment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedAttachment {
    pub name: String,
    pub role: AttachmentRole,
    pub media_type: String,
    /// When it was attached, ns since the Unix epoch.
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

/// One channel of the summary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSummary {
    pub id: u16,
    pub topic: String,
    pub channel: ChannelKind,
    /// The schema name, empty for a schema-less channel.
    pub schema: String,
    pub message_encoding: String,
    pub messages: u64,
}

/// What a recording holds, from its summary section (no message is decompressed).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Summary {
    /// Channels by id.
    pub channels: Vec<ChannelSummary>,
    /// All messages.
    pub messages: u64,
    /// Log time of the first and last message, ns since the Unix epoch; `None` when empty.
    pub time_span_ns: Option<(u64, u64)>,
    /// The sessions of the channels' keys.
    pub sessions: BTreeSet<SessionId>,
    pub attachments: u64,
    pub metadata_records: u64,
    pub chunks: u64,
}

impl Summary {
    /// Messages per topic, summed over its channels.
    pub fn messages_per_topic(&self) -> BTreeMap<&str, u64> {
        let mut out = BTreeMap::new();
        for c in &self.channels {
            *out.entry(c.topic.as_str()).or_insert(0) += c.messages;
        }
        out
    }
}

/// A finished recording, in memory.
#[derive(Debug)]
pub struct RecordingReader {
    bytes: Vec<u8>,
    summary: mcap::Summary,
}

impl RecordingReader {
    /// Reads a recording file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ReadError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| ReadError::Open {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_bytes(bytes)
    }

    /// Reads a recording from its bytes.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, ReadError> {
        let summary = mcap::Summary::read(&bytes)?.ok_or(ReadError::NoSummary)?;
        Ok(Self { bytes, summary })
    }

    /// The recording's summary.
    pub fn summary(&self) -> Summary {
        let stats = self.summary.stats.as_ref();
        let count = |id: u16| {
            stats
                .and_then(|s| s.channel_message_counts.get(&id))
                .copied()
                .unwrap_or(0)
        };
        let mut channels: Vec<ChannelSummary> = self
            .summary
            .channels
            .values()
            .map(|c| ChannelSummary {
                id: c.id,
                topic: c.topic.clone(),
                channel: channel_kind(c),
                schema: c
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                message_encoding: c.message_encoding.clone(),
                messages: count(c.id),
            })
            .collect();
        channels.sort_by_key(|c| c.id);
        let sessions = channels
            .iter()
            .filter_map(|c| MessageKey::parse(&c.topic).ok())
            .map(|k| k.session)
            .collect();
        let messages = stats.map_or(0, |s| s.message_count);
        Summary {
            channels,
            messages,
            time_span_ns: stats
                .filter(|s| s.message_count > 0)
                .map(|s| (s.message_start_time, s.message_end_time)),
            sessions,
            attachments: stats.map_or(0, |s| u64::from(s.attachment_count)),
            metadata_records: stats.map_or(0, |s| u64::from(s.metadata_count)),
            chunks: stats.map_or(0, |s| u64::from(s.chunk_count)),
        }
    }

    /// Every message, in log-time order (ties in file order).
    pub fn messages(&self) -> Result<Vec<RecordedMessage>, ReadError> {
        let mut keys = BTreeMap::new();
        let mut out = Vec::new();
        for message in mcap::MessageStream::new(&self.bytes)? {
            let message = message?;
            let channel = &message.channel;
            let key = keys
                .entry(channel.id)
                .or_insert_with(|| MessageKey::parse(&channel.topic).ok())
                .clone();
            out.push(RecordedMessage {
                topic: channel.topic.clone(),
                key,
                channel: channel_kind(channel),
                sequence: message.sequence,
                log_time_ns: message.log_time,
                publish_time_ns: message.publish_time,
                payload: message.data.into_owned(),
            });
        }
        out.sort_by_key(|m| m.log_time_ns);
        Ok(out)
    }

    /// The recording's metadata.
    pub fn metadata(&self) -> Result<RecordingMetadata, ReadError> {
        let records = self
            .summary
            .metadata_indexes
            .iter()
            .map(|index| mcap::read::metadata(&self.bytes, index))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(RecordingMetadata::from_records(&records)?)
    }

    /// Every attachment, in file order.
    pub fn attachments(&self) -> Result<Vec<RecordedAttachment>, ReadError> {
        self.summary
            .attachment_indexes
            .iter()
            .map(|index| {
                let a = mcap::read::attachment(&self.bytes, index)?;
                Ok(RecordedAttachment {
                    role: AttachmentRole::from_name(&a.name),
                    name: a.name,
                    media_type: a.media_type,
                    log_time_ns: a.log_time,
                    data: a.data.into_owned(),
                })
            })
            .collect()
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
}

fn channel_kind(channel: &mcap::Channel<'_>) -> ChannelKind {
    let undecoded = channel
        .metadata
        .get(UNDECODED_METADATA_KEY)
        .is_some_and(|v| v == "true");
    ChannelKind::classify(channel.schema.as_ref().map(|s| s.name.as_str()), undecoded)
}
