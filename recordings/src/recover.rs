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
//!
//! The hash chain ([`crate::hashchain`]) is recomputed over the records kept; a
//! `same.recovered` record at the end says how many records the last checkpoint that still
//! matches covers (the signed prefix), so the prefix stays verifiable and the tail is marked
//! unsigned. [`recover_file`] never writes over its input: it writes a temporary file beside
//! the output and renames it into place.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::hashchain::{
    CHAIN_VERSION, CHECKPOINT_RECORD, ChainRecord, HashChain, RECOVERED_RECORD, SIGNATURE_RECORD,
    parse_head,
};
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
    /// Records of the hash chain kept, and how many of them the last checkpoint that still
    /// matches covers (the signed prefix, when the input was signed).
    pub chain_records: u64,
    pub chain_checked_records: u64,
}

/// Why recovery failed.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    #[error("not an MCAP file: it does not start with the MCAP magic")]
    NotMcap,
    #[error("nothing to recover: the file ends before its MCAP header record is complete")]
    NoHeader,
    #[error("refusing to write over the input `{0}`: give another --out")]
    SameFile(String),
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
///
/// The output is written to a temporary file beside it and renamed into place once
/// complete, so a failure leaves no partial output; an output that is the input (the same
/// path, or a link to the same file) is refused before anything is written.
pub fn recover_file(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    let read_err = |source| RecoverError::Read {
        path: input.display().to_string(),
        source,
    };
    let source = BufReader::new(File::open(input).map_err(read_err)?);
    if same_file(input, output) {
        return Err(RecoverError::SameFile(input.display().to_string()));
    }
    let create = |source| RecoverError::Create {
        path: output.display().to_string(),
        source,
    };
    let dir = match output.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recovered".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(create)?;
    let result = (|| {
        let mut sink = BufWriter::new(file);
        let report =
            recover_stream(source, &mut sink, &ReadOptions::default()).map_err(|e| match e {
                RecoverError::Io(source) => read_err(source),
                e => e,
            })?;
        sink.into_inner()
            .map_err(|e| RecoverError::Io(e.into_error()))?
            .sync_all()?;
        Ok::<_, RecoverError>(report)
    })();
    match result {
        Ok(report) => {
            std::fs::rename(&tmp, output).map_err(create)?;
            Ok(report)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// Whether `a` and `b` name one file (the same path, or links to one inode).
fn same_file(a: &Path, b: &Path) -> bool {
    if let (Ok(x), Ok(y)) = (a.canonicalize(), b.canonicalize()) {
        if x == y {
            return true;
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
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
        // Nothing, or a header record cut short or unreadable: nothing to recover.
        None | Some(Err(_)) => return Err(RecoverError::NoHeader),
        _ => String::new(),
    };
    let mut writer = mcap_options(&WriterOptions::default())
        .profile(profile)
        .create(output)?;
    let mut tail_unreadable = false;
    let mut chain = KeptChain::default();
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
                            copy(&mut writer, r, &mut report, &mut chain)?;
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
            r => copy(&mut writer, r, &mut report, &mut chain)?,
        }
    }
    let pos = records.pos;
    // The rest of the input is only counted.
    let rest = records.read + std::io::copy(&mut input, &mut std::io::sink())?;
    report.bytes_in = rest;
    if tail_unreadable || !report.input_complete {
        report.bytes_dropped += rest - pos;
    }
    report.chain_records = chain.chain.records();
    report.chain_checked_records = chain.checked;
    writer.write_metadata(&mcap::records::Metadata {
        name: RECOVERED_RECORD.to_owned(),
        metadata: [
            ("chain".to_owned(), CHAIN_VERSION.to_owned()),
            ("records".to_owned(), chain.chain.records().to_string()),
            ("head".to_owned(), hex::encode(chain.chain.head())),
            ("signed_records".to_owned(), chain.checked.to_string()),
            (
                "reason".to_owned(),
                format!(
                    "rebuilt by same recover from a {} file: records after {} are not signed",
                    if report.input_complete {
                        "complete"
                    } else {
                        "cut"
                    },
                    chain.checked
                ),
            ),
        ]
        .into(),
    })?;
    writer.finish()?;
    writer.into_inner().flush()?;
    Ok(report)
}

/// Copies one data-section record (outside or inside a chunk) to the output.
fn copy<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    record: Record<'_>,
    report: &mut RecoverReport,
    chain: &mut KeptChain,
) -> Result<(), RecoverError> {
    chain.observe(&record, report.messages_dropped);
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

/// The hash chain of the records kept, and the records the last matching checkpoint covers.
#[derive(Debug, Default)]
struct KeptChain {
    chain: HashChain,
    checked: u64,
    /// Set once a record was dropped: later records no longer chain.
    broken: bool,
}

impl KeptChain {
    /// Extends the chain by a record about to be copied (`dropped`: messages dropped so far).
    fn observe(&mut self, record: &Record<'_>, dropped: u64) {
        if dropped > 0 {
            self.broken = true;
        }
        if let Record::Metadata(m) = record {
            if m.name == CHECKPOINT_RECORD || m.name == SIGNATURE_RECORD {
                let head = m.metadata.get("head").and_then(|h| parse_head(h));
                let records = m.metadata.get("records").and_then(|r| r.parse().ok());
                if !self.broken
                    && head == Some(self.chain.head())
                    && records == Some(self.chain.records())
                {
                    self.checked = self.chain.records();
                }
                return;
            }
        }
        if let Some(r) = ChainRecord::of(record) {
            self.chain.push(&r);
        }
    }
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
