//! [`RecordingReader`]: messages, metadata, attachments and a summary of a finished recording.
//!
//! The file is never read into memory whole: [`RecordingReader::open`] reads its summary
//! section, and [`RecordingReader::stream`] decompresses one chunk at a time, so memory does
//! not grow with the file. Every length and offset is bounded before it is used
//! ([`ReadOptions`]): records (inside chunks too) by [`ReadOptions::record_length_limit`],
//! and the summary's chunk, attachment and metadata indexes by the file's length. A file
//! without its summary (cut off by a crash) is refused with [`ReadError::NoSummary`]: run
//! [`crate::recover::recover`] on it first.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{Cursor, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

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
    /// A summary index points outside the file.
    #[error("{what} at offset {offset} + {length} bytes lies outside the {file_len}-byte file")]
    BadIndex {
        what: &'static str,
        offset: u64,
        length: u64,
        file_len: u64,
    },
    /// A record (or a chunk's content) longer than [`ReadOptions::record_length_limit`].
    #[error("{what} of {length} bytes is longer than the {limit}-byte record limit")]
    TooLong {
        what: &'static str,
        length: u64,
        limit: u64,
    },
    #[error("reading the recording: {0}")]
    Io(#[from] std::io::Error),
    /// A record's length-prefixed field runs past the record.
    #[error(transparent)]
    Bounds(#[from] crate::bounds::FieldOutOfBounds),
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

/// Bounds a [`RecordingReader`] applies before it allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    /// Longest record read, bytes: any record, a record inside a chunk, and a chunk's
    /// compressed and uncompressed content. The default, 128 MiB, holds the largest valid
    /// message (a 64 MiB camera frame is about 86 MiB as base64 JSON) and its chunk.
    pub record_length_limit: u64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            record_length_limit: 128 << 20,
        }
    }
}

impl ReadOptions {
    fn limit(&self) -> usize {
        usize::try_from(self.record_length_limit).unwrap_or(usize::MAX)
    }
}

/// Where a recording's bytes come from.
#[derive(Debug)]
enum Source {
    File(PathBuf),
    Bytes(Vec<u8>),
}

/// Something to read a recording from: a file or bytes in memory.
trait ReadSeek: Read + Seek {}
impl<T: Read + Seek> ReadSeek for T {}

impl Source {
    fn open(&self) -> Result<Box<dyn ReadSeek + '_>, ReadError> {
        Ok(match self {
            Source::File(path) => Box::new(std::io::BufReader::new(File::open(path).map_err(
                |source| ReadError::Open {
                    path: path.display().to_string(),
                    source,
                },
            )?)),
            Source::Bytes(bytes) => Box::new(Cursor::new(bytes.as_slice())),
        })
    }
}

/// A finished recording: its summary in memory, its records read on demand.
#[derive(Debug)]
pub struct RecordingReader {
    source: Source,
    file_len: u64,
    summary: mcap::Summary,
    options: ReadOptions,
}

impl RecordingReader {
    /// Opens a recording file and reads its summary, with the default [`ReadOptions`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ReadError> {
        Self::open_with(path, ReadOptions::default())
    }

    /// Opens a recording file and reads its summary within `options`.
    pub fn open_with(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, ReadError> {
        let path = path.as_ref();
        let file_len = std::fs::metadata(path)
            .map_err(|source| ReadError::Open {
                path: path.display().to_string(),
                source,
            })?
            .len();
        Self::new(Source::File(path.to_owned()), file_len, options)
    }

    /// Reads a recording from its bytes, with the default [`ReadOptions`].
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, ReadError> {
        Self::from_bytes_with(bytes, ReadOptions::default())
    }

    /// Reads a recording from its bytes within `options`.
    pub fn from_bytes_with(bytes: Vec<u8>, options: ReadOptions) -> Result<Self, ReadError> {
        let file_len = bytes.len() as u64;
        Self::new(Source::Bytes(bytes), file_len, options)
    }

    fn new(source: Source, file_len: u64, options: ReadOptions) -> Result<Self, ReadError> {
        let mut input = source.open()?;
        check_summary_section(&mut input, file_len, &options)?;
        let mut reader = SummaryReader::new_with_options(
            SummaryReaderOptions::default()
                .with_file_size(file_len)
                .with_record_length_limit(options.limit()),
        );
        while let Some(event) = reader.next_event() {
            let event = match event {
                // An MCAP file that does not end in the magic was cut off: it has no summary.
                Err(mcap::McapError::BadMagic) if starts_with_magic(&mut input)? => {
                    return Err(ReadError::NoSummary);
                }
                other => other?,
            };
            match event {
                SummaryReadEvent::ReadRequest(n) => {
                    let read = input.read(reader.insert(n))?;
                    reader.notify_read(read);
                }
                SummaryReadEvent::SeekRequest(to) => {
                    let pos = input.seek(to)?;
                    reader.notify_seeked(pos);
                }
            }
        }
        drop(input);
        let summary = reader.finish().ok_or(ReadError::NoSummary)?;
        let this = Self {
            source,
            file_len,
            summary,
            options,
        };
        this.check_indexes()?;
        Ok(this)
    }

    /// Checks that every index of the summary lies inside the file.
    fn check_indexes(&self) -> Result<(), ReadError> {
        let inside = |what, offset: u64, length: u64| match offset.checked_add(length) {
            Some(end) if end <= self.file_len => Ok(()),
            _ => Err(ReadError::BadIndex {
                what,
                offset,
                length,
                file_len: self.file_len,
            }),
        };
        for c in &self.summary.chunk_indexes {
            inside("a chunk", c.chunk_start_offset, c.chunk_length)?;
            inside(
                "a chunk's message indexes",
                c.message_index_offsets.values().copied().min().unwrap_or(0),
                c.message_index_length,
            )?;
        }
        for a in &self.summary.attachment_indexes {
            inside("an attachment", a.offset, a.length)?;
        }
        for m in &self.summary.metadata_indexes {
            inside("a metadata record", m.offset, m.length)?;
        }
        Ok(())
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

    /// Every message, in file order, one chunk decompressed at a time.
    pub fn stream(&self) -> Result<MessageStream<'_>, ReadError> {
        Ok(MessageStream {
            input: self.source.open()?,
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default().with_record_length_limit(self.options.limit()),
            ),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            done: false,
        })
    }

    /// Every message, in log-time order (ties in file order).
    pub fn messages(&self) -> Result<Vec<RecordedMessage>, ReadError> {
        let mut out = self.stream()?.collect::<Result<Vec<_>, _>>()?;
        out.sort_by_key(|m| m.log_time_ns);
        Ok(out)
    }

    /// The bytes of the record at `offset` (opcode, length and body), checked against the
    /// file and the record limit.
    fn record_at(
        &self,
        what: &'static str,
        offset: u64,
        length: u64,
    ) -> Result<Vec<u8>, ReadError> {
        if length > self.options.record_length_limit {
            return Err(ReadError::TooLong {
                what,
                length,
                limit: self.options.record_length_limit,
            });
        }
        let mut input = self.source.open()?;
        input.seek(SeekFrom::Start(offset))?;
        let mut bytes = Vec::new();
        input.take(length).read_to_end(&mut bytes)?;
        if let Some((&opcode, rest)) = bytes.split_first() {
            crate::bounds::check_record(opcode, rest.get(8..).unwrap_or_default())?;
        }
        Ok(bytes)
    }

    /// The recording's metadata.
    pub fn metadata(&self) -> Result<RecordingMetadata, ReadError> {
        let records = self
            .summary
            .metadata_indexes
            .iter()
            .map(|index| {
                let bytes = self.record_at("a metadata record", index.offset, index.length)?;
                let at_start = mcap::records::MetadataIndex {
                    offset: 0,
                    ..index.clone()
                };
                Ok(mcap::read::metadata(&bytes, &at_start)?)
            })
            .collect::<Result<Vec<_>, ReadError>>()?;
        Ok(RecordingMetadata::from_records(&records)?)
    }

    /// Every attachment, in file order.
    pub fn attachments(&self) -> Result<Vec<RecordedAttachment>, ReadError> {
        self.summary
            .attachment_indexes
            .iter()
            .map(|index| {
                let bytes = self.record_at("an attachment", index.offset, index.length)?;
                let at_start = mcap::records::AttachmentIndex {
                    offset: 0,
                    ..index.clone()
                };
                let a = mcap::read::attachment(&bytes, &at_start)?;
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
}

/// Whether `input` starts with the MCAP magic (read from the start).
fn starts_with_magic(input: &mut dyn ReadSeek) -> Result<bool, ReadError> {
    input.seek(SeekFrom::Start(0))?;
    let mut magic = [0u8; 8];
    Ok(input.read_exact(&mut magic).is_ok() && magic == *mcap::MAGIC)
}

/// Bytes of the footer record (opcode, length, summary start, summary offset start, CRC)
/// and the closing magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 20 + 8;

/// Walks the summary section (from the footer's `summary_start` to the footer) one record at
/// a time before the `mcap` crate reads it: each record must fit the section and the record
/// limit, and its fields its body ([`crate::bounds::check_record`]). A file too short for a
/// footer, or without a summary, passes: the summary reader reports those.
fn check_summary_section(
    input: &mut dyn ReadSeek,
    file_len: u64,
    options: &ReadOptions,
) -> Result<(), ReadError> {
    let Some(footer_at) = file_len.checked_sub(FOOTER_AND_MAGIC) else {
        return Ok(());
    };
    input.seek(SeekFrom::Start(footer_at))?;
    let mut footer = [0u8; 17];
    input.read_exact(&mut footer)?;
    if footer[0] != mcap::records::op::FOOTER {
        return Ok(());
    }
    let summary_start = u64::from_le_bytes([
        footer[9], footer[10], footer[11], footer[12], footer[13], footer[14], footer[15],
        footer[16],
    ]);
    if summary_start == 0 {
        return Ok(());
    }
    if summary_start > footer_at {
        return Err(ReadError::BadIndex {
            what: "the summary section",
            offset: summary_start,
            length: 0,
            file_len,
        });
    }
    input.seek(SeekFrom::Start(summary_start))?;
    let mut pos = summary_start;
    let mut body = Vec::new();
    while pos < footer_at {
        let mut head = [0u8; 9];
        input.read_exact(&mut head)?;
        let opcode = head[0];
        let length = u64::from_le_bytes([
            head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8],
        ]);
        let end = (pos + 9).checked_add(length).filter(|&e| e <= footer_at);
        let Some(end) = end else {
            return Err(ReadError::BadIndex {
                what: "a summary record",
                offset: pos,
                length,
                file_len,
            });
        };
        if length > options.record_length_limit {
            return Err(ReadError::TooLong {
                what: "a summary record",
                length,
                limit: options.record_length_limit,
            });
        }
        body.clear();
        (&mut *input).take(length).read_to_end(&mut body)?;
        crate::bounds::check_record(opcode, &body)?;
        pos = end;
    }
    input.seek(SeekFrom::Start(0))?;
    Ok(())
}

/// What a [`MessageStream`] knows of a channel.
#[derive(Debug)]
struct StreamChannel {
    topic: String,
    key: Option<MessageKey>,
    channel: ChannelKind,
}

/// The messages of a recording in file order, one chunk decompressed at a time
/// ([`RecordingReader::stream`]).
pub struct MessageStream<'a> {
    input: Box<dyn ReadSeek + 'a>,
    reader: LinearReader,
    /// Schema names by id.
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, StreamChannel>,
    done: bool,
}

impl std::fmt::Debug for MessageStream<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MessageStream")
            .field("channels", &self.channels)
            .finish_non_exhaustive()
    }
}

impl MessageStream<'_> {
    fn next_message(&mut self) -> Result<Option<RecordedMessage>, ReadError> {
        while let Some(event) = self.reader.next_event() {
            let (opcode, data) = match event? {
                LinearReadEvent::ReadRequest(n) => {
                    let read = self.input.read(self.reader.insert(n))?;
                    self.reader.notify_read(read);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            match crate::bounds::parse_record(opcode, data)? {
                Record::Schema { header, .. } => {
                    self.schemas.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    let schema = self.schemas.get(&c.schema_id).map(String::as_str);
                    let undecoded = c
                        .metadata
                        .get(UNDECODED_METADATA_KEY)
                        .is_some_and(|v| v == "true");
                    self.channels.insert(
                        c.id,
                        StreamChannel {
                            key: MessageKey::parse(&c.topic).ok(),
                            channel: ChannelKind::classify(schema, undecoded),
                            topic: c.topic,
                        },
                    );
                }
                Record::Message { header, data } => {
                    let channel = self.channels.get(&header.channel_id).ok_or(
                        mcap::McapError::UnknownChannel(header.sequence, header.channel_id),
                    )?;
                    return Ok(Some(RecordedMessage {
                        topic: channel.topic.clone(),
                        key: channel.key.clone(),
                        channel: channel.channel.clone(),
                        sequence: header.sequence,
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        payload: data.into_owned(),
                    }));
                }
                Record::DataEnd(_) => return Ok(None),
                _ => {}
            }
        }
        Ok(None)
    }
}

impl Iterator for MessageStream<'_> {
    type Item = Result<RecordedMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let item = self.next_message().transpose();
        if !matches!(item, Some(Ok(_))) {
            self.done = true;
        }
        item
    }
}

fn channel_kind(channel: &mcap::Channel<'_>) -> ChannelKind {
    let undecoded = channel
        .metadata
        .get(UNDECODED_METADATA_KEY)
        .is_some_and(|v| v == "true");
    ChannelKind::classify(channel.schema.as_ref().map(|s| s.name.as_str()), undecoded)
}
