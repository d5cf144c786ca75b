//! Reading source files under the shared folder, recording each file's digest for the
//! manifest.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::BuildError;
use super::store::FileDigest;

/// The source files of one build.
#[derive(Debug)]
pub struct Inputs {
    root: PathBuf,
    read: BTreeMap<String, FileDigest>,
}

impl Inputs {
    /// Files under `root` (the `data/semantic` folder).
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_owned(),
            read: BTreeMap::new(),
        }
    }

    /// The bytes of `rel` (a path relative to the root, `/`-separated).
    pub fn bytes(&mut self, rel: &str) -> Result<Vec<u8>, BuildError> {
        let path = self.root.join(rel);
        let bytes = std::fs::read(&path).map_err(|source| BuildError::Io {
            path: path.clone(),
            source,
        })?;
        self.read.insert(rel.to_owned(), FileDigest::of(&bytes));
        Ok(bytes)
    }

    /// The text of `rel`, which must be UTF-8.
    pub fn text(&mut self, rel: &str) -> Result<String, BuildError> {
        let bytes = self.bytes(rel)?;
        String::from_utf8(bytes).map_err(|e| BuildError::parse(rel, 0, e.to_string()))
    }

    /// Every file read so far, by relative path.
    pub fn digests(self) -> BTreeMap<String, FileDigest> {
        self.read
    }
}

/// The rows of a tab-separated file with a header line, as string records.
pub fn tsv_rows(rel: &str, text: &str) -> Result<Vec<csv::StringRecord>, BuildError> {
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(b'\t')
        .flexible(true)
        .from_reader(text.as_bytes());
    reader
        .records()
        .enumerate()
        .map(|(i, r)| r.map_err(|e| BuildError::parse(rel, i + 2, e.to_string())))
        .collect()
}
