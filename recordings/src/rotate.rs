//! [`RotatingWriter`]: one open recording file per session, so that interleaved sessions each
//! go to their own file; a new file of a session whenever its current one passes a size
//! limit; and a session's file finished once the session has been idle for a while (or on
//! [`RotatingWriter::close_session`]). Files are named `<prefix>-<session>-<seq>.mcap`, `seq`
//! counting from `0000` per session; an existing file is never overwritten.
//!
//! Messages whose key has no session (`_`, such as agent status) or no SAMe key at all go to
//! a file of their own, `<prefix>-_-<seq>.mcap`, so that they never split a session's
//! recording.
//!
//! Each file of a session chains to the final head of the session's previous file
//! (`same.signing`'s `prev_head`, see [`crate::hashchain`]), so a removed or reordered file
//! is detected; with a key ([`RotatingWriter::with_signing_key`]) every file is signed.
//!
//! Every open file flushes on [`RotatingWriter::flush`]: a kill loses at most the chunk in
//! progress of each open file, and every completed chunk stays readable.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use same_schemas::ids::{NOT_APPLICABLE, is_valid_id};
use same_schemas::{AnyMessage, MessageKey, SessionId};

use crate::foxglove::FoxgloveSchema;
use crate::hashchain::{ChainLink, Head, PrevHead};
use crate::metadata::RecordingMetadata;
use crate::signing::RecorderKey;
use crate::writer::{Received, RecordingWriter, Signing, WriteError, WriterOptions};

/// Where and when a [`RotatingWriter`] starts and finishes files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RotationPolicy {
    /// Directory of the files.
    pub dir: PathBuf,
    /// First part of every file name; an id (`[A-Za-z0-9_.-]`, 1-64 characters).
    pub prefix: String,
    /// A file is closed at the first chunk boundary past this size, bytes.
    pub max_file_bytes: u64,
    /// A session's file is finished by [`RotatingWriter::close_idle`] once no message of the
    /// session has been logged for this long, nanoseconds of log time. `u64::MAX`: never.
    pub idle_close_ns: u64,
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
    /// The open file of each session (`_` for messages without one).
    open: BTreeMap<SessionId, OpenFile>,
    /// The sequence number the next file of a session starts from.
    next_seq: BTreeMap<SessionId, u32>,
    /// Every file started, in the order started.
    files: Vec<PathBuf>,
    key: Option<RecorderKey>,
    /// The sequence number and final chain head of each session's last finished file.
    last_heads: BTreeMap<SessionId, (u32, Head)>,
}

#[derive(Debug)]
struct OpenFile {
    path: PathBuf,
    seq: u32,
    writer: RecordingWriter<Counting<BufWriter<File>>>,
    written: Arc<AtomicU64>,
    /// Log time of the latest message written, ns since the Unix epoch.
    last_log_ns: u64,
}

impl RotatingWriter {
    /// A writer that opens a session's first file on the session's first message.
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
            open: BTreeMap::new(),
            next_seq: BTreeMap::new(),
            files: Vec::new(),
            key: None,
            last_heads: BTreeMap::new(),
        })
    }

    /// Signs every file started from now on with `key` (`None`: unsigned files, which say
    /// so in their `same.signing` record).
    pub fn with_signing_key(mut self, key: Option<RecorderKey>) -> Self {
        self.key = key;
        self
    }

    /// Records a decoded message in its session's file (see [`RecordingWriter::write`]).
    pub fn write(
        &mut self,
        key: &MessageKey,
        message: &AnyMessage,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        self.file_for(Some(&key.session), log_time_ns)?
            .write(key, message, log_time_ns)
    }

    /// Records a payload as received in its session's file (see
    /// [`RecordingWriter::write_received`]).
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

    /// Records a Foxglove message (scene, transform) in `session`'s file (see
    /// [`RecordingWriter::write_foxglove`]).
    pub fn write_foxglove<T: FoxgloveSchema>(
        &mut self,
        session: &SessionId,
        topic: &str,
        message: &T,
        log_time_ns: u64,
    ) -> Result<(), WriteError> {
        self.file_for(Some(session), log_time_ns)?
            .write_foxglove(topic, message, log_time_ns)
    }

    /// Closes the chunk in progress of every open file and flushes it to disk, so that a
    /// crash loses nothing written before (see [`RecordingWriter::flush`]).
    pub fn flush(&mut self) -> Result<(), WriteError> {
        for open in self.open.values_mut() {
            open.writer.flush()?;
        }
        Ok(())
    }

    /// Finishes the files of the sessions that have logged nothing for the policy's
    /// `idle_close_ns` before `now_ns` (ns since the Unix epoch), and returns them.
    pub fn close_idle(&mut self, now_ns: u64) -> Result<Vec<PathBuf>, WriteError> {
        let idle: Vec<SessionId> = self
            .open
            .iter()
            .filter(|(_, f)| now_ns.saturating_sub(f.last_log_ns) >= self.policy.idle_close_ns)
            .map(|(s, _)| s.clone())
            .collect();
        let mut closed = Vec::new();
        for session in idle {
            closed.extend(self.close_session(&session)?);
        }
        Ok(closed)
    }

    /// Finishes the open file of `session`, if any, and returns it. A later message of the
    /// session starts its next file.
    pub fn close_session(&mut self, session: &SessionId) -> Result<Option<PathBuf>, WriteError> {
        match self.open.remove(session) {
            Some(open) => {
                let path = open.path.clone();
                self.last_heads
                    .insert(session.clone(), (open.seq, open.writer.chain_head()));
                open.finish()?;
                Ok(Some(path))
            }
            None => Ok(None),
        }
    }

    /// The file being written for `session` (`_` for messages without a session), if any.
    pub fn current_path(&self, session: &SessionId) -> Option<&Path> {
        self.open.get(session).map(|f| f.path.as_path())
    }

    /// The files being written, by session.
    pub fn open_paths(&self) -> Vec<PathBuf> {
        self.open.values().map(|f| f.path.clone()).collect()
    }

    /// Finishes every open file and returns every file written, in the order started.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, WriteError> {
        // Finish every file even when one fails; report the first error.
        let mut first_error = None;
        for (_, open) in std::mem::take(&mut self.open) {
            if let Err(e) = open.finish() {
                first_error.get_or_insert(e);
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(self.files),
        }
    }

    fn path(&self, session: &SessionId, seq: u32) -> PathBuf {
        self.policy
            .dir
            .join(format!("{}-{session}-{seq:04}.mcap", self.policy.prefix))
    }

    /// The writer for a message of `session`, opening the session's file first when it has
    /// none, or its next file when the current one is full.
    fn file_for(
        &mut self,
        session: Option<&SessionId>,
        log_time_ns: u64,
    ) -> Result<&mut RecordingWriter<Counting<BufWriter<File>>>, WriteError> {
        let session = session.cloned().unwrap_or_else(SessionId::na);
        let full = self
            .open
            .get(&session)
            .is_some_and(|f| f.written.load(Ordering::Relaxed) >= self.policy.max_file_bytes);
        if full {
            self.close_session(&session)?;
        }
        if !self.open.contains_key(&session) {
            let file = self.open_file(&session, log_time_ns)?;
            self.open.insert(session.clone(), file);
        }
        match self.open.get_mut(&session) {
            Some(open) => {
                open.last_log_ns = open.last_log_ns.max(log_time_ns);
                Ok(&mut open.writer)
            }
            None => Err(WriteError::Io(io::Error::other(
                "no recording file is open",
            ))),
        }
    }

    fn open_file(&mut self, session: &SessionId, log_time_ns: u64) -> Result<OpenFile, WriteError> {
        let mut seq = self.next_seq.get(session).copied().unwrap_or(0);
        let (file, path) = loop {
            let path = self.path(session, seq);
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
        self.next_seq.insert(session.clone(), seq + 1);
        let written = Arc::new(AtomicU64::new(0));
        let sink = Counting {
            inner: BufWriter::new(file),
            position: 0,
            written: Arc::clone(&written),
        };
        let prev = match (seq, self.last_heads.get(session)) {
            (0, _) => PrevHead::None,
            (s, Some(&(last, head))) if last + 1 == s => PrevHead::Known(head),
            _ => PrevHead::Unknown,
        };
        let signing = Signing {
            key: self.key.clone(),
            link: ChainLink {
                session: session.to_string(),
                file_index: seq,
                prev,
            },
        };
        let mut writer =
            RecordingWriter::with_signing(sink, &self.metadata, self.options, signing)?;
        if let Some(c) = &self.config {
            writer.attach_config(&c.file_name, &c.media_type, &c.bytes, log_time_ns)?;
        }
        self.files.push(path.clone());
        Ok(OpenFile {
            path,
            seq,
            writer,
            written,
            last_log_ns: log_time_ns,
        })
    }
}

impl OpenFile {
    /// Writes the summary and footer and syncs the file to disk.
    fn finish(self) -> Result<(), WriteError> {
        let sink = self.writer.finish()?;
        sink.inner
            .into_inner()
            .map_err(|e| WriteError::Io(e.into_error()))?
            .sync_all()?;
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
