//! SHA-256 as lowercase hex: the one helper of the workspace (asset manifests, envelope asset
//! lists, recording attachments, cache keys, model digests).

use std::io::Read;
use std::path::Path;

use sha2::{Digest, Sha256};

/// Lowercase hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: impl AsRef<[u8]>) -> String {
    hex::encode(Sha256::digest(bytes.as_ref()))
}

/// Lowercase hex SHA-256 of a file's bytes, read in 1 MiB blocks (a model file of gigabytes
/// is never held in memory).
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256Hex::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            return Ok(hasher.finish());
        }
        hasher.update(&buf[..n]);
    }
}

/// An incremental SHA-256 whose result is lowercase hex (for digests over several parts).
#[derive(Debug, Clone, Default)]
pub struct Sha256Hex(Sha256);

impl Sha256Hex {
    /// An empty digest.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends `bytes`.
    pub fn update(&mut self, bytes: impl AsRef<[u8]>) -> &mut Self {
        self.0.update(bytes.as_ref());
        self
    }

    /// Appends `bytes` after their length (`u64`, little-endian), so that parts cannot run
    /// into each other.
    pub fn update_framed(&mut self, bytes: impl AsRef<[u8]>) -> &mut Self {
        let bytes = bytes.as_ref();
        self.0.update((bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
        self
    }

    /// The digest, lowercase hex.
    pub fn finish(self) -> String {
        hex::encode(self.0.finalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_digests() {
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            sha256_hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let mut h = Sha256Hex::new();
        h.update("a").update("bc");
        assert_eq!(h.finish(), sha256_hex("abc"));
        let mut framed = Sha256Hex::new();
        framed.update_framed("abc");
        let mut by_hand = Vec::from(3u64.to_le_bytes());
        by_hand.extend_from_slice(b"abc");
        assert_eq!(framed.finish(), sha256_hex(by_hand));
    }

    #[test]
    fn a_file_digest_is_its_bytes_digest() {
        let dir = std::env::temp_dir().join(format!("same-digest-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("blob");
        let bytes: Vec<u8> = (0..3_000_000u32).map(|i| (i % 251) as u8).collect();
        std::fs::write(&path, &bytes).expect("write");
        assert_eq!(sha256_file(&path).expect("read"), sha256_hex(&bytes));
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
