//! The database's embedding matrix, computed once and cached on disk.
//!
//! The cache file is keyed by the SHA-256 of the embedder's digest and the id and retrieval
//! text of every unit, so a new model or a changed database never reads a stale matrix. File
//! layout (little-endian): the magic `SAMEEMB1`, the 64-hex-digit key, `dim` (u32), `rows`
//! (u64), then `rows × dim` `f32` values. A file that does not match is rebuilt.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};

use crate::db::Unit;
use crate::embed::{BATCH_SIZE, EmbedError, Embeddings, MiniLm, VectorsError};

/// Units embedded per progress step.
const CHUNK: usize = 16 * BATCH_SIZE;

const MAGIC: &[u8; 8] = b"SAMEEMB1";
/// Bumped whenever [`unit_text`] changes, so old caches are not reused.
const TEXT_VERSION: &str = "unit-text-v1";
/// Bumped whenever the arithmetic behind the stored vectors changes (the summation order of
/// [`crate::embed::vectors::dot`], which normalises them), so that a cached matrix always has
/// the bits a fresh build would give.
const NUMERICS_VERSION: &str = "dot-16-lanes";
const KEY_HEX: usize = 64;
const HEADER_BYTES: usize = MAGIC.len() + KEY_HEX + 4 + 8;

/// An error building or caching the embedding matrix.
#[derive(Debug, thiserror::Error)]
pub enum IndexError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Embed(#[from] EmbedError),
    #[error(transparent)]
    Vectors(#[from] VectorsError),
}

/// Where the cache file lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheLocation {
    /// `~/.cache/same/index`.
    Default,
    /// A folder of the caller's choosing (tests use a temporary one).
    Dir(PathBuf),
    /// Compute every time; write nothing.
    Off,
}

impl CacheLocation {
    fn dir(&self) -> Option<PathBuf> {
        match self {
            Self::Default => Some(same_schemas::local::cache_dir().join("index")),
            Self::Dir(d) => Some(d.clone()),
            Self::Off => None,
        }
    }
}

/// The text of a unit that is embedded and searched: its symptom `s`, followed by its
/// diagnosis anchor `d` when it has one (`"jaundice; gallstones"`), so that complaints that
/// name a suspected diagnosis find it.
pub fn unit_text(unit: &Unit) -> String {
    match unit.diagnosis.as_deref() {
        Some(d) => format!("{}; {d}", unit.symptom),
        None => unit.symptom.clone(),
    }
}

/// The embedding matrix of a list of units, one row per unit in order.
#[derive(Debug, Clone)]
pub struct EmbeddingCache {
    key: String,
    vectors: Embeddings,
    path: Option<PathBuf>,
    cached: bool,
}

impl EmbeddingCache {
    /// The cache key of `units` under the embedder with digest `model_digest`.
    pub fn key(model_digest: &str, units: &[Unit]) -> String {
        let mut h = same_schemas::digest::Sha256Hex::new();
        for part in [TEXT_VERSION, NUMERICS_VERSION, model_digest] {
            h.update_framed(part);
        }
        for u in units {
            for part in [u.id.as_str(), unit_text(u).as_str()] {
                h.update_framed(part);
            }
        }
        h.finish()
    }

    /// Reads the matrix from the cache at `location`, or embeds every unit (showing a progress
    /// bar on a terminal) and writes it there.
    pub fn load_or_build(
        embedder: &MiniLm,
        units: &[Unit],
        location: &CacheLocation,
    ) -> Result<Self, IndexError> {
        let key = Self::key(embedder.digest(), units);
        let path = location.dir().map(|d| d.join(format!("{key}.bin")));
        if let Some(p) = &path
            && let Some(vectors) = read(p, &key, embedder.dim(), units.len())
        {
            return Ok(Self {
                key,
                vectors,
                path,
                cached: true,
            });
        }
        let vectors = embed_all(embedder, units)?;
        if let Some(p) = &path {
            write(p, &key, &vectors)?;
        }
        Ok(Self {
            key,
            vectors,
            path,
            cached: false,
        })
    }

    /// The cache key.
    pub fn cache_key(&self) -> &str {
        &self.key
    }

    /// The cache file, unless caching is off.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Whether the matrix was read from the cache rather than computed.
    pub fn was_cached(&self) -> bool {
        self.cached
    }

    /// The matrix, one row per unit.
    pub fn vectors(&self) -> &Embeddings {
        &self.vectors
    }

    /// The matrix, by value.
    pub fn into_vectors(self) -> Embeddings {
        self.vectors
    }
}

/// Embeds the units in file order, [`CHUNK`] at a time (each chunk batched by length by
/// [`MiniLm::embed`]), so the matrix is the same bits
/// on every run.
fn embed_all(embedder: &MiniLm, units: &[Unit]) -> Result<Embeddings, IndexError> {
    let bar = ProgressBar::new(units.len() as u64).with_message("embedding semantic units");
    if let Ok(style) =
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed_precise}, eta {eta}]")
    {
        bar.set_style(style);
    }
    let texts: Vec<String> = units.iter().map(unit_text).collect();
    let mut out = Embeddings::empty(embedder.dim())?;
    for batch in texts.chunks(CHUNK) {
        let refs: Vec<&str> = batch.iter().map(String::as_str).collect();
        out.extend(&embedder.embed(&refs)?)?;
        bar.inc(batch.len() as u64);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// The cached matrix at `path`, if the file exists and matches `key` and the shape.
fn read(path: &Path, key: &str, dim: usize, rows: usize) -> Option<Embeddings> {
    let bytes = fs::read(path).ok()?;
    let (header, body) = bytes.split_at_checked(HEADER_BYTES)?;
    let (magic, rest) = header.split_at(MAGIC.len());
    let (file_key, rest) = rest.split_at(KEY_HEX);
    let (file_dim, file_rows) = rest.split_at(4);
    let file_dim = u32::from_le_bytes(file_dim.try_into().ok()?) as usize;
    let file_rows = u64::from_le_bytes(file_rows.try_into().ok()?) as usize;
    if magic != MAGIC
        || file_key != key.as_bytes()
        || file_dim != dim
        || file_rows != rows
        || body.len() != rows * dim * 4
    {
        return None;
    }
    let data = body
        .chunks_exact(4)
        .map(|c| c.try_into().map(f32::from_le_bytes))
        .collect::<Result<Vec<f32>, _>>()
        .ok()?;
    Embeddings::from_normalized(dim, data).ok()
}

/// Writes the matrix to `path` through a temporary file, so a reader never sees half a file.
fn write(path: &Path, key: &str, vectors: &Embeddings) -> Result<(), IndexError> {
    let io = |p: &Path| {
        let p = p.to_owned();
        move |source| IndexError::Io { path: p, source }
    };
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(io(dir))?;
    }
    let mut bytes = Vec::with_capacity(HEADER_BYTES + vectors.as_slice().len() * 4);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(key.as_bytes());
    bytes.extend_from_slice(&(vectors.dim() as u32).to_le_bytes());
    bytes.extend_from_slice(&(vectors.len() as u64).to_le_bytes());
    for x in vectors.as_slice() {
        bytes.extend_from_slice(&x.to_le_bytes());
    }
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let mut f = fs::File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(&bytes).map_err(io(&tmp))?;
    f.sync_all().map_err(io(&tmp))?;
    fs::rename(&tmp, path).map_err(io(path))
}

#[cfg(test)]
mod tests {
    use same_schemas::vocab::{LocationKey, OrganKey};

    use super::*;
    use crate::db::{Basis, SourceId};
    use crate::embed::minilm::tests::tiny;

    fn unit(symptom: &str, diagnosis: Option<&str>) -> Unit {
        let organ = OrganKey::new("liver").expect("organ");
        let basis = Basis {
            source: SourceId::Curated,
            reference: "test".into(),
            excerpt: symptom.into(),
        };
        Unit::new(symptom, diagnosis, organ, [LocationKey::WHOLE], basis)
    }

    #[test]
    fn the_matrix_is_cached_and_reused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let m = tiny(12);
        let units = [
            unit("right upper belly pain", Some("liver")),
            unit("swollen leg", None),
        ];
        let loc = CacheLocation::Dir(dir.path().to_owned());
        let first = EmbeddingCache::load_or_build(&m, &units, &loc).expect("build");
        assert!(!first.was_cached());
        assert!(first.path().is_some_and(Path::is_file));
        let second = EmbeddingCache::load_or_build(&m, &units, &loc).expect("load");
        assert!(second.was_cached());
        assert_eq!(first.vectors(), second.vectors());
        let direct = m
            .embed(&["right upper belly pain; liver", "swollen leg"])
            .expect("embed");
        assert_eq!(first.vectors(), &direct);
    }

    #[test]
    fn a_changed_database_or_a_damaged_file_is_rebuilt() {
        let dir = tempfile::tempdir().expect("tempdir");
        let m = tiny(12);
        let loc = CacheLocation::Dir(dir.path().to_owned());
        let a = [unit("swollen leg", None)];
        let b = [unit("swollen leg", Some("kidney"))];
        let ca = EmbeddingCache::load_or_build(&m, &a, &loc).expect("a");
        let cb = EmbeddingCache::load_or_build(&m, &b, &loc).expect("b");
        assert_ne!(ca.cache_key(), cb.cache_key());
        assert!(!cb.was_cached());
        let path = ca.path().expect("path").to_owned();
        fs::write(&path, b"SAMEEMB1 truncated").expect("damage");
        let again = EmbeddingCache::load_or_build(&m, &a, &loc).expect("rebuilt");
        assert!(!again.was_cached());
        assert_eq!(again.vectors(), ca.vectors());
    }

    #[test]
    fn caching_can_be_off() {
        let m = tiny(12);
        let c = EmbeddingCache::load_or_build(&m, &[unit("pain", None)], &CacheLocation::Off)
            .expect("build");
        assert!(c.path().is_none());
        assert_eq!(c.vectors().len(), 1);
    }
}
