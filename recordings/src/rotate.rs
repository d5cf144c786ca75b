//! [`RotatingWriter`]: one recording file per session, and a new file whenever the current
//! one passes a size limit. Files are named `<prefix>-<session>-<seq>.mcap`, `seq` counting
//! from `0000` per session; an existing file is never overwritten.
//!
//! Messages whose key has no session (`_`, such as agent status) or no SAMe key at all go to
//! the file currently open, so that they never split a session's recording.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use same_schemas::ids::{NOT_APPLICABLE, is_valid_id};
use same_schemas::{AnyMessage, MessageKey, SessionId};

use crate::foxglove::FoxgloveSchema;
use crate::metadata::RecordingMetadata;
use crate::writer::{Received, RecordingWriter, WriteError, WriterOptions};

/// Where and when a [`RotatingWriter`] starts new files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RotationPolicy {
    /// Directory of the files.
    pub dir: PathBuf,
    /// First part of every file name; an id (`[A-Za-z0-9_.-]`, 1-64 characters).
    pub prefix: String,
    /// A file is closed at the first chunk boundary past this size, bytes.
    pub max_file_bytes: u64,
}

/// A file attached to every recording file (the configuration file).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigAttachment {
    pub file_name: String,
    pub media_type: String,
    pub bytes: Vec<u8>,
}

/// Writes a stream of messages into per-session, size-limited recording files.
#[derive(Debug)]
pub struct RotatingWriter {
    policy: RotationPolicy,
    metadata: RecordingMetadata,
    options: WriterOptions,
    config: Option<ConfigAttachment>,
    current: Option<OpenFile>,
    files: Vec<PathBuf>,
}

#[derive(Debug)]
struct OpenFile {
    session: SessionId,
    seq: u32,
    writer: RecordingWriter<Counting<BufWriter<File>>>,
    written: Arc<AtomicU64>,
}

impl RotatingWriter {
    /// A writer that opens its first file on the first message.
    pub fn new(
        policy: RotationPolicy,
        metadata: RecordingMetadata,
        options: WriterOptions,
        config: Option<ConfigAttachment>,
    ) -> Result<Self, WriteError> {
        if !is_valid_id(&policy.prefix) || policy.prefix == NOT_APPLICABLE {
            return Err(WriteError::BadFileName(policy.prefix));
        }
        metadata.validate()?;
        Ok(Self {
            policy,
            metadata,
            options,
            config,
            current: None,
            files: Vec::new(),
        })
    }

    /// Records a decoded message (see [`RecordingWriter::write`]).
    pub fn write(
        &mut self,
        key: &MessageKey,
        message: &AnyMessage,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        self.file_for(Some(&key.session), log_time_ns)?
            .write(key, message, log_time_ns)
    }

    /// Records a payload as received (see [`RecordingWriter::write_received`]).
    pub fn write_received(
        &mut self,
        key_expr: &str,
        payload: &[u8],
        log_time_ns: u64,
    ) -> Result<Received, WriteError> {
        let session = MessageKey::parse(key_expr).ok().map(|k| k.session);
        self.file_for(session.as_ref(), log_time_ns)?
            .write_received(key_expr, payload, log_time_ns)
    }

    /// Records a Foxglove message (scene, transform) in the open file (see
    /// [`RecordingWriter::write_foxglove`]).
    pub fn write_foxglove<T: FoxgloveSchema>(
        &mut self,
        topic: &str,
        message: &T,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        self.file_for(None, log_time_ns)?
            .write_foxglove(topic, message, log_time_ns)
    }

    /// Closes the chunk in progress of the open file and flushes it to disk, so that a crash
    /// loses nothing written before (see [`RecordingWriter::flush`]).
    pub fn flush(&mut self) -> Result<(), WriteError> {
        match &mut self.current {
            Some(open) => open.writer.flush(),
            None => Ok(()),
        }
    }

    /// The file being written, if any.
    pub fn current_path(&self) -> Option<PathBuf> {
        self.current.as_ref().map(|f| self.path(&f.session, f.seq))
    }

    /// Finishes the open file and returns every file written, in order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, WriteError> {
        self.close()?;
        Ok(self.files)
    }

    fn path(&self, session: &SessionId, seq: u32) -> PathBuf {
        self.policy
            .dir
            .join(format!("{}-{session}-{seq:04}.mcap", self.policy.prefix))
    }

    /// The writer for a message of `session`, rotating first when the session changes or the
    /// current file is full.
    fn file_for(
        &mut self,
        session: Option<&SessionId>,
        log_time_ns: u64,
    ) -> Result<&mut RecordingWriter<Counting<BufWriter<File>>>, WriteError> {
        let session = session.filter(|s| s.as_str() != NOT_APPLICABLE);
        let next = match (&self.current, session) {
            (None, s) => Some((s.cloned().unwrap_or_else(SessionId::na), 0)),
            (Some(open), Some(s)) if *s != open.session => Some((s.clone(), 0)),
            (Some(open), _)
                if open.written.load(Ordering::Relaxed) >= self.policy.max_file_bytes =>
            {
                Some((open.session.clone(), open.seq + 1))
            }
            (Some(_), _) => None,
        };
        if let Some((session, seq)) = next {
            self.close()?;
            self.open(session, seq, log_time_ns)?;
        }
        match &mut self.current {
            Some(open) => Ok(&mut open.writer),
            None => Err(WriteError::Io(io::Error::other(
                "no recording file is open",
            ))),
        }
    }

    fn open(
        &mut self,
        session: SessionId,
        mut seq: u32,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        let (file, path) = loop {
            let path = self.path(&session, seq);
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(file) => break (file, path),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => seq += 1,
                Err(source) => {
                    return Err(WriteError::Create {
                        path: path.display().to_string(),
                        source,
                    });
                }
            }
        };
        let written = Arc::new(AtomicU64::new(0));
        let sink = Counting {
            inner: BufWriter::new(file),
            position: 0,
            written: Arc::clone(&written),
        };
        let mut writer = RecordingWriter::new(sink, &self.metadata, self.options)?;
        if let Some(c) = &self.config {
            writer.attach_config(&c.file_name, &c.media_type, &c.bytes, log_time_ns)?;
        }
        self.files.push(path);
        self.current = Some(OpenFile {
            session,
            seq,
            writer,
            written,
        });
        Ok(())
    }

    fn close(&mut self) -> Result<(), WriteError> {
        if let Some(open) = self.current.take() {
            let sink = open.writer.finish()?;
            sink.inner
                .into_inner()
                .map_err(|e| WriteError::Io(e.into_error()))?
                .sync_all()?;
        }
        Ok(())
    }
}

/// A sink that publishes the furthest position written, bytes.
#[derive(Debug)]
struct Counting<W> {
    inner: W,
    position: u64,
    written: Arc<AtomicU64>,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.position += n as u64;
        self.written.fetch_max(self.position, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Counting<W> {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.position = self.inner.seek(pos)?;
        Ok(self.position)
    }
}

/// The files of a recording directory with the given prefix, sorted by name (session, then
/// sequence).
pub fn recording_files(dir: &Path, prefix: &str) -> io::Result<Vec<PathBuf>> {
    let start = format!("{prefix}-");
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "mcap")
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(&start))
        })
        .collect();
    out.sort();
    Ok(out)
}
