//! Recorder keys: the Ed25519 key pair a recorder signs its recordings with
//! (`ed25519-dalek`, RFC 8032 Ed25519; no cryptography of our own).
//!
//! # Files
//! - `recorder.key`: the 32-byte secret seed as 64 lowercase hex digits and a newline; mode
//!   0600. [`RecorderKey::load`] refuses a key file that others can read or its group can
//!   write (0600 and 0400 pass; so does 0440, a Kubernetes secret mounted for the pod's
//!   `fsGroup`).
//! - `recorder.pub`: the 32-byte public key as 64 lowercase hex digits and a newline.
//!
//! The **fingerprint** of a public key is the first 16 hex digits of the SHA-256 of its 32
//! bytes: short enough to read out, for people; trust decisions compare whole keys.

use std::fmt;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use ed25519_dalek::{Signature, Signer as _, SigningKey, Verifier as _, VerifyingKey};
use sha2::{Digest, Sha256};

/// File name of the secret key that [`generate_files`] writes.
pub const SECRET_FILE: &str = "recorder.key";
/// File name of the public key that [`generate_files`] writes.
pub const PUBLIC_FILE: &str = "recorder.pub";

/// Why a key could not be made, read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("cannot read key file `{path}`: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot write key file `{path}`: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("key file `{0}` already exists; remove it first or choose another directory")]
    Exists(String),
    #[error(
        "key file `{path}` is open to others (mode {mode:o}); run `chmod 600 {path}` (a secret key must not be readable by others)"
    )]
    Permissions { path: String, mode: u32 },
    #[error("`{0}` is not an Ed25519 key: expected 64 hex digits (32 bytes)")]
    Malformed(String),
    #[error("`{0}` is not a valid Ed25519 public key")]
    BadPublicKey(String),
    #[error("the operating system gave no randomness for a new key: {0}")]
    Random(String),
}

/// An Ed25519 public key (32 bytes).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct PublicKey(VerifyingKey);

impl PublicKey {
    /// Parses 64 hex digits (surrounding white space ignored).
    pub fn from_hex(text: &str) -> Result<Self, KeyError> {
        let bytes = parse_32(text)?;
        VerifyingKey::from_bytes(&bytes)
            .map(Self)
            .map_err(|_| KeyError::BadPublicKey(text.trim().to_owned()))
    }

    /// Reads a `recorder.pub` file.
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        Self::from_hex(&read_text(path)?)
    }

    /// A public key given as a `recorder.pub` file or as its 64 hex digits.
    pub fn from_file_or_hex(arg: &str) -> Result<Self, KeyError> {
        let path = Path::new(arg);
        if path.is_file() {
            Self::load(path)
        } else {
            Self::from_hex(arg)
        }
    }

    /// The 32 key bytes.
    pub fn to_bytes(&self) -> [u8; 32] {
        self.0.to_bytes()
    }

    /// The key as 64 lowercase hex digits.
    pub fn to_hex(&self) -> String {
        hex::encode(self.to_bytes())
    }

    /// The first 16 hex digits of the SHA-256 of the key bytes.
    pub fn fingerprint(&self) -> String {
        let digest = Sha256::digest(self.to_bytes());
        hex::encode(&digest[..8])
    }

    /// Whether `signature` (64 bytes) is this key's Ed25519 signature of `message`.
    pub fn verify(&self, message: &[u8], signature: &[u8; 64]) -> bool {
        self.0
            .verify(message, &Signature::from_bytes(signature))
            .is_ok()
    }
}

impl fmt::Debug for PublicKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PublicKey({})", self.fingerprint())
    }
}

impl fmt::Display for PublicKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ed25519 {}", self.fingerprint())
    }
}

/// A recorder's secret signing key.
#[derive(Clone)]
pub struct RecorderKey(SigningKey);

impl fmt::Debug for RecorderKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "RecorderKey({})", self.public().fingerprint())
    }
}

impl RecorderKey {
    /// A new key from the operating system's random source.
    pub fn generate() -> Result<Self, KeyError> {
        let mut seed = [0u8; 32];
        getrandom::fill(&mut seed).map_err(|e| KeyError::Random(e.to_string()))?;
        Ok(Self(SigningKey::from_bytes(&seed)))
    }

    /// The key of a 32-byte seed.
    pub fn from_seed(seed: [u8; 32]) -> Self {
        Self(SigningKey::from_bytes(&seed))
    }

    /// Reads a `recorder.key` file, refusing one that others can read or its group can write.
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        check_private(path)?;
        Ok(Self::from_seed(parse_32(&read_text(path)?)?))
    }

    /// The public half.
    pub fn public(&self) -> PublicKey {
        PublicKey(self.0.verifying_key())
    }

    /// The Ed25519 signature of `message`.
    pub fn sign(&self, message: &[u8]) -> [u8; 64] {
        self.0.sign(message).to_bytes()
    }

    /// Writes `dir/recorder.key` (mode 0600, never over an existing file) and
    /// `dir/recorder.pub`; returns their paths.
    pub fn write_files(&self, dir: &Path) -> Result<(PathBuf, PathBuf), KeyError> {
        std::fs::create_dir_all(dir).map_err(|source| KeyError::Write {
            path: dir.display().to_string(),
            source,
        })?;
        let secret = dir.join(SECRET_FILE);
        let public = dir.join(PUBLIC_FILE);
        for p in [&secret, &public] {
            if p.exists() {
                return Err(KeyError::Exists(p.display().to_string()));
            }
        }
        write_new(
            &secret,
            format!("{}\n", hex::encode(self.0.to_bytes())).as_bytes(),
            0o600,
        )?;
        write_new(
            &public,
            format!("{}\n", self.public().to_hex()).as_bytes(),
            0o644,
        )?;
        Ok((secret, public))
    }

    /// The key in `dir/recorder.key`, made (with its `recorder.pub`) when there is none.
    /// Returns the key and whether it was made now.
    pub fn load_or_create(dir: &Path) -> Result<(Self, bool), KeyError> {
        let secret = dir.join(SECRET_FILE);
        if secret.exists() {
            return Ok((Self::load(&secret)?, false));
        }
        let key = Self::generate()?;
        key.write_files(dir)?;
        Ok((key, true))
    }
}

fn read_text(path: &Path) -> Result<String, KeyError> {
    std::fs::read_to_string(path).map_err(|source| KeyError::Read {
        path: path.display().to_string(),
        source,
    })
}

fn parse_32(text: &str) -> Result<[u8; 32], KeyError> {
    let t = text.trim();
    let bytes = hex::decode(t).map_err(|_| KeyError::Malformed(abbreviate(t)))?;
    bytes
        .try_into()
        .map_err(|_| KeyError::Malformed(abbreviate(t)))
}

/// Key text for an error message: never a whole (possibly secret) value.
fn abbreviate(t: &str) -> String {
    if t.len() > 12 {
        format!(
            "{}... ({} characters)",
            t.chars().take(8).collect::<String>(),
            t.len()
        )
    } else {
        t.to_owned()
    }
}

#[cfg(unix)]
fn check_private(path: &Path) -> Result<(), KeyError> {
    use std::os::unix::fs::PermissionsExt as _;
    let meta = std::fs::metadata(path).map_err(|source| KeyError::Read {
        path: path.display().to_string(),
        source,
    })?;
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o027 != 0 {
        return Err(KeyError::Permissions {
            path: path.display().to_string(),
            mode,
        });
    }
    Ok(())
}

#[cfg(not(unix))]
fn check_private(_path: &Path) -> Result<(), KeyError> {
    Ok(())
}

/// Creates `path` (never over an existing file) with `mode` and writes `bytes`, synced.
fn write_new(path: &Path, bytes: &[u8], mode: u32) -> Result<(), KeyError> {
    let err = |source| KeyError::Write {
        path: path.display().to_string(),
        source,
    };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.mode(mode);
    }
    #[cfg(not(unix))]
    let _ = mode;
    let mut file = options.open(path).map_err(err)?;
    file.write_all(bytes).map_err(err)?;
    file.sync_all().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_round_trip_with_private_mode() {
        let dir = tempfile::tempdir().expect("tempdir");
        let key = RecorderKey::generate().expect("key");
        let (secret, public) = key.write_files(dir.path()).expect("write");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(&secret)
                .expect("meta")
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        let back = RecorderKey::load(&secret).expect("load");
        assert_eq!(back.public(), key.public());
        assert_eq!(PublicKey::load(&public).expect("pub"), key.public());
        assert!(matches!(
            key.write_files(dir.path()),
            Err(KeyError::Exists(_))
        ));
        let sig = key.sign(b"m");
        assert!(key.public().verify(b"m", &sig));
        assert!(!key.public().verify(b"n", &sig));
    }

    #[cfg(unix)]
    #[test]
    fn refuses_a_key_others_can_read() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = tempfile::tempdir().expect("tempdir");
        let (secret, _) = RecorderKey::generate()
            .expect("key")
            .write_files(dir.path())
            .expect("write");
        std::fs::set_permissions(&secret, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        assert!(matches!(
            RecorderKey::load(&secret),
            Err(KeyError::Permissions { .. })
        ));
    }

    #[test]
    fn rejects_malformed_keys() {
        assert!(matches!(
            PublicKey::from_hex("abcd"),
            Err(KeyError::Malformed(_))
        ));
        let long = "z".repeat(64);
        assert!(matches!(
            PublicKey::from_hex(&long),
            Err(KeyError::Malformed(m)) if !m.contains(&long)
        ));
    }
}
