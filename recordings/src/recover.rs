//! Recovery of a recording cut off mid-write (no summary, no footer).
//!
//! The writer emits each chunk whole (see [`crate::writer`]), so a cut leaves a run of
//! complete records followed by one partial record. [`recover`] walks the records from the
//! start, keeps every complete one (metadata, attachments, schemas, channels and chunks
//! that decompress whole), stops at the first incomplete or unparseable record, and writes
//! a valid recording with a fresh summary and indexes. Channel and schema ids, sequence
//! numbers, times and payloads are kept exactly.
//!
//! The input is streamed one record at a time within [`ReadOptions`]: a record (a chunk
//! included) longer than [`ReadOptions::record_length_limit`] ends the readable part, and a
//! chunk holding a record longer than the limit is dropped before that record is allocated,
//! so memory does not grow with the file.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::reader::ReadOptions;
use crate::writer::{WriterOptions, mcap_options};

/// Length of an MCAP record's framing: opcode (1 byte) and body length (8 bytes).
const RECORD_PREFIX: u64 = 9;

/// What [`recover`] kept and dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecoverReport {
    /// Messages written to the output.
    pub messages_kept: u64,
    /// Messages of a kept chunk whose channel was never defined (not written).
    pub messages_dropped: u64,
    /// Chunks kept whole.
    pub chunks_kept: u64,
    /// Complete chunks that failed to decompress or parse (skipped).
    pub chunks_dropped: u64,
    pub metadata_kept: u64,
    pub attachments_kept: u64,
    /// Size of the input, bytes.
    pub bytes_in: u64,
    /// Bytes of the input not carried over: the partial record at the cut and any bad chunk.
    pub bytes_dropped: u64,
    /// Whether the input's data section was complete (it ended in a Data End record).
    pub input_complete: bool,
}

/// Why recovery failed.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    #[error("not an MCAP file: it does not start with the MCAP magic")]
    NotMcap,
    #[error("cannot read `{path}`: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot create `{path}`: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    #[error("writing the recovered recording failed: {0}")]
    Write(#[from] mcap::McapError),
    #[error("I/O error finishing the recovered recording: {0}")]
    Io(#[from] std::io::Error),
}

/// Recovers the file at `input` into a new file at `output`, streaming it.
pub fn recover_file(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    let read_err = |source| RecoverError::Read {
        path: input.display().to_string(),
        source,
    };
    let source = BufReader::new(File::open(input).map_err(read_err)?);
    let file = File::create(output).map_err(|source| RecoverError::Create {
        path: output.display().to_string(),
        source,
    })?;
    let mut sink = BufWriter::new(file);
    let report =
        recover_stream(source, &mut sink, &ReadOptions::default()).map_err(|e| match e {
            RecoverError::Io(source) => read_err(source),
            e => e,
        })?;
    sink.into_inner()
        .map_err(|e| RecoverError::Io(e.into_error()))?
        .sync_all()?;
    Ok(report)
}

/// Rewrites the (possibly truncated) recording `input` as a valid recording on `output`.
pub fn recover<W: Write + Seek>(input: &[u8], output: W) -> Result<RecoverReport, RecoverError> {
    recover_stream(input, output, &ReadOptions::default())
}

/// [`recover`] of a stream, read one record at a time within `options`.
pub fn recover_stream<R: Read, W: Write + Seek>(
    mut input: R,
    output: W,
    options: &ReadOptions,
) -> Result<RecoverReport, RecoverError> {
    let mut magic = [0u8; 8];
    let mut got = 0;
    while got < magic.len() {
        match input.read(&mut magic[got..])? {
            0 => return Err(RecoverError::NotMcap),
            n => got += n,
        }
    }
    if magic != *mcap::MAGIC {
        return Err(RecoverError::NotMcap);
    }
    let limit = usize::try_from(options.record_length_limit).unwrap_or(usize::MAX);
    let mut records = Records {
        input: &mut input,
        reader: LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_emit_chunks(true)
                .with_record_length_limit(limit),
        ),
        read: magic.len() as u64,
        pos: magic.len() as u64,
    };
    let mut report = RecoverReport::default();

    let mut first = records.next_record();
    let profile = match &first {
        Some(Ok((_, Item::Record(Record::Header(h))))) => {
            let profile = h.profile.clone();
            first = None;
            profile
        }
        _ => String::new(),
    };
    let mut writer = mcap_options(&WriterOptions::default())
        .profile(profile)
        .create(output)?;
    let mut tail_unreadable = false;
    // The first record was taken out before the writer existed; the loop takes the rest.
    let mut pending = first;
    loop {
        let item = match pending.take() {
            Some(item) => item,
            None => match records.next_record() {
                Some(item) => item,
                None => break,
            },
        };
        let Ok((len, item)) = item else {
            tail_unreadable = true;
            break;
        };
        let record = match item {
            Item::Chunk(raw) => {
                match chunk_records(&raw, limit) {
                    Some(inner) => {
                        report.chunks_kept += 1;
                        for r in inner {
                            copy(&mut writer, r, &mut report)?;
                        }
                    }
                    None => {
                        report.chunks_dropped += 1;
                        report.bytes_dropped += len;
                    }
                }
                continue;
            }
            Item::Record(record) => record,
        };
        match record {
            Record::DataEnd(_) | Record::Footer(_) => {
                report.input_complete = true;
                break;
            }
            Record::ChunkIndex(_)
            | Record::AttachmentIndex(_)
            | Record::MetadataIndex(_)
            | Record::Statistics(_)
            | Record::SummaryOffset(_) => {
                // A summary record: the data section ended without its Data End record.
                report.input_complete = true;
                break;
            }
            r => copy(&mut writer, r, &mut report)?,
        }
    }
    let pos = records.pos;
    // The rest of the input is only counted.
    let rest = records.read + std::io::copy(&mut input, &mut std::io::sink())?;
    report.bytes_in = rest;
    if tail_unreadable || !report.input_complete {
        report.bytes_dropped += rest - pos;
    }
    writer.finish()?;
    writer.into_inner().flush()?;
    Ok(report)
}

/// Copies one data-section record (outside or inside a chunk) to the output.
fn copy<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    record: Record<'_>,
    report: &mut RecoverReport,
) -> Result<(), RecoverError> {
    match record {
        Record::Schema { header, data } => {
            writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data)?;
        }
        Record::Channel(c) => {
            writer.add_channel_with_id(
                c.id,
                c.schema_id,
                &c.topic,
                &c.message_encoding,
                &c.metadata,
            )?;
        }
        Record::Message { header, data } => match writer.write_to_known_channel(&header, &data) {
            Ok(()) => report.messages_kept += 1,
            Err(mcap::McapError::UnknownChannel(..)) => report.messages_dropped += 1,
            Err(e) => return Err(e.into()),
        },
        Record::Metadata(m) => {
            writer.write_metadata(&m)?;
            report.metadata_kept += 1;
        }
        Record::Attachment { header, data, .. } => {
            writer.attach(&mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data,
            })?;
            report.attachments_kept += 1;
        }
        // Message indexes are rebuilt by the writer; the header was handled first.
        _ => {}
    }
    Ok(())
}

/// Every record of a chunk (its whole record: opcode, length, body), or `None` when the
/// chunk does not decompress and parse whole. A record inside it longer than `limit` drops
/// it before anything is allocated for the record.
fn chunk_records(raw: &[u8], limit: usize) -> Option<Vec<Record<'static>>> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_record_length_limit(limit),
    );
    let mut input = raw;
    let mut out = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            LinearReadEvent::ReadRequest(n) => {
                let k = n.min(input.len());
                reader.insert(k).copy_from_slice(&input[..k]);
                reader.notify_read(k);
                input = &input[k..];
            }
            LinearReadEvent::Record { opcode, data } => {
                out.push(crate::bounds::parse_record(opcode, data).ok()?.into_owned());
            }
        }
    }
    Some(out)
}

/// A record of the data section: a chunk, kept raw to be read on its own, or another record.
enum Item {
    Chunk(Vec<u8>),
    Record(Record<'static>),
}

/// The records of a stream after the magic, each owned and with its full length. Ends at
/// the end of the input; yields an error for a partial record, one longer than the limit,
/// or a complete record that does not parse.
struct Records<'r, R> {
    input: &'r mut R,
    reader: LinearReader,
    /// Bytes read from the input.
    read: u64,
    /// Offset of the next record.
    pos: u64,
}

impl<R: Read> Records<'_, R> {
    fn next_record(&mut self) -> Option<Result<(u64, Item), crate::reader::ReadError>> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let read = match self.input.read(self.reader.insert(n)) {
                        Ok(read) => read,
                        Err(e) => return Some(Err(e.into())),
                    };
                    self.read += read as u64;
                    self.reader.notify_read(read);
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let len = RECORD_PREFIX + data.len() as u64;
                    if opcode == mcap::records::op::CHUNK {
                        let mut raw = Vec::with_capacity(len as usize);
                        raw.push(opcode);
                        raw.extend_from_slice(&(data.len() as u64).to_le_bytes());
                        raw.extend_from_slice(data);
                        self.pos += len;
                        return Some(Ok((len, Item::Chunk(raw))));
                    }
                    return Some(match crate::bounds::parse_record(opcode, data) {
                        Ok(record) => {
                            self.pos += len;
                            Ok((len, Item::Record(record.into_owned())))
                        }
                        Err(e) => Err(e),
                    });
                }
                Err(e) => return Some(Err(e.into())),
            }
        }
        None
    }
}
