//! Recovery of a recording cut off mid-write (no summary, no footer).
//!
//! The writer emits each chunk whole (see [`crate::writer`]), so a cut leaves a run of
//! complete records followed by one partial record. [`recover`] walks the records from the
//! start, keeps every complete one (metadata, attachments, schemas, channels and chunks
//! that decompress whole), stops at the first incomplete or unparseable record, and writes
//! a valid recording with a fresh summary and indexes. Channel and schema ids, sequence
//! numbers, times and payloads are kept exactly.

use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use mcap::records::Record;

use crate::writer::{WriterOptions, mcap_options};

/// Length of an MCAP record's framing: opcode (1 byte) and body length (8 bytes).
const RECORD_PREFIX: usize = 9;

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

/// Recovers the file at `input` into a new file at `output`.
pub fn recover_file(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    let bytes = std::fs::read(input).map_err(|source| RecoverError::Read {
        path: input.display().to_string(),
        source,
    })?;
    let file = File::create(output).map_err(|source| RecoverError::Create {
        path: output.display().to_string(),
        source,
    })?;
    let mut sink = BufWriter::new(file);
    let report = recover(&bytes, &mut sink)?;
    sink.into_inner()
        .map_err(|e| RecoverError::Io(e.into_error()))?
        .sync_all()?;
    Ok(report)
}

/// Rewrites the (possibly truncated) recording `input` as a valid recording on `output`.
pub fn recover<W: Write + Seek>(input: &[u8], output: W) -> Result<RecoverReport, RecoverError> {
    if !input.starts_with(mcap::MAGIC) {
        return Err(RecoverError::NotMcap);
    }
    let mut records = Records {
        input,
        pos: mcap::MAGIC.len(),
    };
    let mut report = RecoverReport {
        bytes_in: input.len() as u64,
        ..RecoverReport::default()
    };

    let mut first = records.next();
    let profile = match &first {
        Some(Ok((_, Record::Header(h)))) => {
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
    for item in first.into_iter().chain(records.by_ref()) {
        let Ok((len, record)) = item else {
            tail_unreadable = true;
            break;
        };
        match record {
            Record::Chunk { header, data } => match chunk_records(header, &data) {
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
            },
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
    if tail_unreadable || !report.input_complete {
        report.bytes_dropped += (input.len() - records.pos) as u64;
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

/// Every record of a chunk, or `None` when the chunk does not decompress and parse whole.
fn chunk_records<'a>(
    header: mcap::records::ChunkHeader,
    data: &'a [u8],
) -> Option<Vec<Record<'a>>> {
    mcap::read::ChunkReader::new(header, data)
        .ok()?
        .collect::<Result<Vec<_>, _>>()
        .ok()
}

/// The complete records of a byte string after the magic, with each record's full length.
/// Ends at the end of the input or at a partial record; yields an error for a complete
/// record that does not parse.
struct Records<'a> {
    input: &'a [u8],
    /// Offset of the next record.
    pos: usize,
}

impl<'a> Iterator for Records<'a> {
    type Item = Result<(u64, Record<'a>), mcap::McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        let rest = self.input.get(self.pos..)?;
        let (&opcode, after_op) = rest.split_first()?;
        let length = u64::from_le_bytes(after_op.get(..8)?.try_into().ok()?);
        let end = usize::try_from(length).ok()?.checked_add(RECORD_PREFIX)?;
        let body = rest.get(RECORD_PREFIX..end)?;
        match mcap::parse_record(opcode, body) {
            Ok(record) => {
                self.pos += end;
                Some(Ok((end as u64, record)))
            }
            Err(e) => Some(Err(e)),
        }
    }
}
