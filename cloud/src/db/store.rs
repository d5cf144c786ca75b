//! The database file: zstd-compressed JSON lines, a header line then one unit per line, and
//! its JSON build manifest.

use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::unit::Unit;

/// The `format` field of the header line.
pub const FORMAT: &str = "same-semantic-db";
/// The version of the file format; bump it on any change to the unit fields.
pub const FORMAT_VERSION: u32 = 1;
/// zstd level: slow to write, small to commit, fast to read.
const ZSTD_LEVEL: i32 = 19;

/// An error reading or writing the database file.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} line {line}: {source}")]
    Json {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
}

/// The first line of the file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
    units: usize,
}

/// The size and SHA-256 of a written file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileDigest {
    pub bytes: u64,
    pub sha256: String,
}

impl FileDigest {
    /// The digest of `bytes`.
    pub fn of(bytes: &[u8]) -> Self {
        Self {
            bytes: bytes.len() as u64,
            sha256: same_schemas::digest::sha256_hex(bytes),
        }
    }
}

/// The semantic prior database: validated units, sorted by organ, symptom and id.
///
/// Two databases are equal when their units are; where the database was read from
/// (its file digest) is not part of its value.
#[derive(Debug, Clone, Default)]
pub struct Database {
    units: Vec<Unit>,
    /// The digest of the compressed file this database was read from, if it was read.
    origin: Option<FileDigest>,
}

impl PartialEq for Database {
    fn eq(&self, other: &Self) -> bool {
        self.units == other.units
    }
}

impl Eq for Database {}

impl Database {
    /// A database of `units`, sorted into file order.
    pub fn new(mut units: Vec<Unit>) -> Self {
        units.sort_by(|a, b| {
            (a.organ, &a.symptom, &a.diagnosis, &a.id).cmp(&(
                b.organ,
                &b.symptom,
                &b.diagnosis,
                &b.id,
            ))
        });
        Self {
            units,
            origin: None,
        }
    }

    /// The digest of the database file: the one it was read from, or, for a database
    /// built in memory, that of the bytes [`Database::write`] would write.
    pub fn digest(&self) -> Result<FileDigest, StoreError> {
        match &self.origin {
            Some(d) => Ok(d.clone()),
            None => Ok(FileDigest::of(&self.to_bytes()?)),
        }
    }

    /// The units, in file order.
    pub fn units(&self) -> &[Unit] {
        &self.units
    }

    /// The uncompressed file content.
    fn to_jsonl(&self) -> Result<Vec<u8>, serde_json::Error> {
        let header = Header {
            format: FORMAT.into(),
            version: FORMAT_VERSION,
            units: self.units.len(),
        };
        let mut out = serde_json::to_vec(&header)?;
        out.push(b'\n');
        for u in &self.units {
            serde_json::to_writer(&mut out, u)?;
            out.push(b'\n');
        }
        Ok(out)
    }

    /// The compressed file content: the same units always give the same bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, StoreError> {
        let format = |reason: String| StoreError::Format {
            path: PathBuf::new(),
            reason,
        };
        let jsonl = self.to_jsonl().map_err(|e| format(e.to_string()))?;
        zstd::encode_all(jsonl.as_slice(), ZSTD_LEVEL).map_err(|e| format(e.to_string()))
    }

    /// Writes the database to `path` and returns the file's digest.
    pub fn write(&self, path: &Path) -> Result<FileDigest, StoreError> {
        let bytes = self.to_bytes().map_err(|e| with_path(e, path))?;
        write_file(path, &bytes)?;
        Ok(FileDigest::of(&bytes))
    }

    /// Reads a database written by [`Database::write`].
    pub fn load(path: &Path) -> Result<Self, StoreError> {
        let io = |source| StoreError::Io {
            path: path.to_owned(),
            source,
        };
        let bytes = fs::read(path).map_err(io)?;
        Self::read_compressed(&bytes, path)
    }

    /// The committed database, compiled into the binary: run time needs no file.
    pub fn committed() -> Result<Self, StoreError> {
        const BYTES: &[u8] = include_bytes!("../../assets/semantic_db_v1.jsonl.zst");
        Self::read_compressed(BYTES, Path::new(super::DEFAULT_DB_PATH))
    }

    /// Reads the compressed file content; `path` names the origin in errors.
    fn read_compressed(bytes: &[u8], path: &Path) -> Result<Self, StoreError> {
        let decoder = zstd::Decoder::new(bytes).map_err(|source| StoreError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut db = Self::read(decoder, path)?;
        db.origin = Some(FileDigest::of(bytes));
        Ok(db)
    }

    /// Reads the decompressed file content; `path` names the origin in errors.
    fn read(decompressed: impl std::io::Read, path: &Path) -> Result<Self, StoreError> {
        let io = |source| StoreError::Io {
            path: path.to_owned(),
            source,
        };
        let reader = BufReader::new(decompressed);
        let mut lines = reader.lines();
        let json = |line, source| StoreError::Json {
            path: path.to_owned(),
            line,
            source,
        };
        let format = |reason: String| StoreError::Format {
            path: path.to_owned(),
            reason,
        };
        let first = lines
            .next()
            .ok_or_else(|| format("empty file".into()))?
            .map_err(io)?;
        let header: Header = serde_json::from_str(&first).map_err(|e| json(1, e))?;
        if header.format != FORMAT || header.version != FORMAT_VERSION {
            return Err(format(format!(
                "expected {FORMAT} v{FORMAT_VERSION}, found {} v{}",
                header.format, header.version
            )));
        }
        let mut units = Vec::with_capacity(header.units);
        for (i, line) in lines.enumerate() {
            let line = line.map_err(io)?;
            units.push(serde_json::from_str::<Unit>(&line).map_err(|e| json(i + 2, e))?);
        }
        if units.len() != header.units {
            return Err(format(format!(
                "header says {} units, found {}",
                header.units,
                units.len()
            )));
        }
        Ok(Self {
            units,
            origin: None,
        })
    }
}

fn with_path(e: StoreError, path: &Path) -> StoreError {
    match e {
        StoreError::Format { reason, .. } => StoreError::Format {
            path: path.to_owned(),
            reason,
        },
        other => other,
    }
}

/// Writes `bytes` to `path`, creating the parent folder.
pub(super) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    let io = |source| StoreError::Io {
        path: path.to_owned(),
        source,
    };
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(io)?;
    }
    let mut f = fs::File::create(path).map_err(io)?;
    f.write_all(bytes).map_err(io)?;
    f.sync_all().map_err(io)
}
