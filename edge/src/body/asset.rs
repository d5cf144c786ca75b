//! The committed body-model asset: encoding, decoding and building it from the shared data.
//!
//! # Format (version 1)
//!
//! `body_model_v1.bin` is the 8-byte magic `SAMEBODY`, a little-endian `u32` format version
//! (1), then one zstd frame whose content is, all integers little-endian:
//!
//! 1. counts, `u32` each: vertices `n`, skin vertices `n_skin`, triangles, bones, targets;
//! 2. base vertices: three planes (x, then y, then z) of `n` `i32` in units of 1e-5 m;
//! 3. skin triangles: `u32` triples;
//! 4. bones, parents first: name (`u16` length + UTF-8), parent `u16` (`0xFFFF` for the root),
//!    roll `f64` (radians), head and tail vertex sets (`u32` count + `u32` indices each);
//! 5. targets: path below `targets/` (`u16` length + UTF-8), then three planes of `n` `i16`
//!    offsets in units of 1e-4 m;
//! 6. skinning weights: `n_skin` `u8` entry counts, then each entry as joint `u16` and weight
//!    `f32`.
//!
//! The planar layout lets zstd find the smoothness of each coordinate. The manifest
//! `body_model_v1.manifest.json` records the file's SHA-256, its size and the source.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use byteorder::{LittleEndian as LE, ReadBytesExt, WriteBytesExt};
use same_schemas::digest::sha256_hex;
use serde::{Deserialize, Serialize};

use super::data::{BoneDef, ModelData, SkinWeights, Target};
use super::error::BodyError;
use super::macros::TargetKey;
use super::source;

/// The asset's magic bytes.
const MAGIC: &[u8; 8] = b"SAMEBODY";
/// The asset format version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// File name of the asset.
pub const ASSET_FILE: &str = "body_model_v1.bin";
/// File name of the manifest.
pub const MANIFEST_FILE: &str = "body_model_v1.manifest.json";
/// The asset's name in envelopes (`AssetRef`).
pub const ASSET_NAME: &str = "makehuman_trunk_limbs";
/// zstd level: the highest, since the asset is built once.
const ZSTD_LEVEL: i32 = 19;
/// Parent code of the root bone.
const NO_PARENT: u16 = u16::MAX;

/// The manifest written next to the asset.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    pub name: String,
    pub format_version: u32,
    pub file: String,
    pub bytes: u64,
    /// Lowercase hex SHA-256 of the asset file.
    pub sha256: String,
    /// What the asset was built from.
    pub source: String,
    /// Lowercase hex SHA-256 of the source's `MANIFEST.tsv`.
    pub source_manifest_sha256: String,
    pub vertices: u32,
    pub skin_vertices: u32,
    pub triangles: u32,
    pub joints: u32,
    pub targets: u32,
}

impl Manifest {
    /// Reads a manifest file.
    pub fn read(path: &Path) -> Result<Self, BodyError> {
        let bytes = std::fs::read(path).map_err(|e| BodyError::io(path, e))?;
        serde_json::from_slice(&bytes).map_err(|source| BodyError::Json {
            path: path.to_owned(),
            source,
        })
    }
}

/// Builds the asset from the shared data directory `shared_dir` (the repository's
/// `../shared`) and writes [`ASSET_FILE`] and [`MANIFEST_FILE`] into `out_dir`.
pub fn build(shared_dir: &Path, out_dir: &Path) -> Result<Manifest, BodyError> {
    let makehuman = shared_dir.join("data/anatomy/makehuman");
    let data = source::read(&makehuman)?;
    let bytes = encode(&data)?;
    let source_manifest = makehuman.join("MANIFEST.tsv");
    let source_bytes =
        std::fs::read(&source_manifest).map_err(|e| BodyError::io(&source_manifest, e))?;
    let manifest = Manifest {
        name: ASSET_NAME.into(),
        format_version: FORMAT_VERSION,
        file: ASSET_FILE.into(),
        bytes: bytes.len() as u64,
        sha256: sha256_hex(&bytes),
        source: "MakeHuman hm08 base mesh, adult macro targets and default rig (MPFB2 via \
                 Anny 0.6.2), data/anatomy/makehuman"
            .into(),
        source_manifest_sha256: sha256_hex(&source_bytes),
        vertices: data.base.len() as u32,
        skin_vertices: data.n_skin,
        triangles: data.triangles.len() as u32,
        joints: data.bones.len() as u32,
        targets: data.targets.len() as u32,
    };
    std::fs::create_dir_all(out_dir).map_err(|e| BodyError::io(out_dir, e))?;
    let asset_path = out_dir.join(ASSET_FILE);
    std::fs::write(&asset_path, &bytes).map_err(|e| BodyError::io(&asset_path, e))?;
    let manifest_path = out_dir.join(MANIFEST_FILE);
    let mut json = serde_json::to_string_pretty(&manifest).map_err(|source| BodyError::Json {
        path: manifest_path.clone(),
        source,
    })?;
    json.push('\n');
    std::fs::write(&manifest_path, json).map_err(|e| BodyError::io(&manifest_path, e))?;
    Ok(manifest)
}

/// The committed asset directory of this crate (`edge/assets`).
pub fn committed_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

/// Encodes a model definition.
pub(crate) fn encode(data: &ModelData) -> Result<Vec<u8>, BodyError> {
    data.check().map_err(BodyError::Asset)?;
    let mut p = Vec::new();
    write_payload(&mut p, data).map_err(|e| BodyError::Asset(format!("encoding: {e}")))?;
    let mut out = Vec::with_capacity(p.len() / 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    let compressed = zstd::bulk::compress(&p, ZSTD_LEVEL)
        .map_err(|e| BodyError::Asset(format!("compressing: {e}")))?;
    out.extend_from_slice(&compressed);
    Ok(out)
}

fn write_payload(w: &mut Vec<u8>, d: &ModelData) -> std::io::Result<()> {
    let count = |n: usize| u32::try_from(n).map_err(std::io::Error::other);
    for n in [
        d.base.len(),
        d.n_skin as usize,
        d.triangles.len(),
        d.bones.len(),
        d.targets.len(),
    ] {
        w.write_u32::<LE>(count(n)?)?;
    }
    for axis in 0..3 {
        for v in &d.base {
            w.write_i32::<LE>(v[axis])?;
        }
    }
    for t in &d.triangles {
        for &i in t {
            w.write_u32::<LE>(i)?;
        }
    }
    for b in &d.bones {
        write_str(w, &b.name)?;
        w.write_u16::<LE>(b.parent.unwrap_or(NO_PARENT))?;
        w.write_f64::<LE>(b.roll)?;
        for set in [&b.head, &b.tail] {
            w.write_u32::<LE>(count(set.len())?)?;
            for &i in set {
                w.write_u32::<LE>(i)?;
            }
        }
    }
    for t in &d.targets {
        write_str(w, &t.key.path())?;
        for axis in 0..3 {
            for o in &t.offsets {
                w.write_i16::<LE>(o[axis])?;
            }
        }
    }
    let sw = &d.weights;
    for v in sw.start.windows(2) {
        w.write_u8(u8::try_from(v[1] - v[0]).map_err(std::io::Error::other)?)?;
    }
    for (&j, &x) in sw.joint.iter().zip(&sw.weight) {
        w.write_u16::<LE>(j)?;
        w.write_f32::<LE>(x)?;
    }
    Ok(())
}

fn write_str(w: &mut Vec<u8>, s: &str) -> std::io::Result<()> {
    w.write_u16::<LE>(u16::try_from(s.len()).map_err(std::io::Error::other)?)?;
    w.write_all(s.as_bytes())
}

/// Largest payload accepted when decoding (guards against a hostile frame header).
const MAX_PAYLOAD: usize = 256 << 20;

/// Decodes and checks an asset.
pub(crate) fn decode(bytes: &[u8]) -> Result<ModelData, BodyError> {
    let header = MAGIC.len() + 4;
    if bytes.len() < header || &bytes[..MAGIC.len()] != MAGIC {
        return Err(BodyError::Asset(
            "not a SAMe body-model asset (bad magic)".into(),
        ));
    }
    let mut version = [0u8; 4];
    version.copy_from_slice(&bytes[MAGIC.len()..header]);
    let version = u32::from_le_bytes(version);
    if version != FORMAT_VERSION {
        return Err(BodyError::Asset(format!(
            "format version {version}, this build reads {FORMAT_VERSION}"
        )));
    }
    let payload = zstd::bulk::decompress(&bytes[header..], MAX_PAYLOAD)
        .map_err(|e| BodyError::Asset(format!("decompressing: {e}")))?;
    let mut r = payload.as_slice();
    let data =
        read_payload(&mut r).map_err(|e| BodyError::Asset(format!("truncated or corrupt: {e}")))?;
    if !r.is_empty() {
        return Err(BodyError::Asset(format!("{} trailing bytes", r.len())));
    }
    data.check().map_err(BodyError::Asset)?;
    Ok(data)
}

/// Reads `n` items, growing the vector as data arrives, so that a corrupt count cannot
/// reserve unbounded memory.
fn read_n<T>(
    r: &mut &[u8],
    n: usize,
    mut item: impl FnMut(&mut &[u8]) -> std::io::Result<T>,
) -> std::io::Result<Vec<T>> {
    let mut out = Vec::with_capacity(n.min(1 << 16));
    for _ in 0..n {
        out.push(item(r)?);
    }
    Ok(out)
}

fn read_payload(r: &mut &[u8]) -> std::io::Result<ModelData> {
    let mut counts = [0usize; 5];
    for c in &mut counts {
        *c = r.read_u32::<LE>()? as usize;
    }
    let [nv, n_skin, nt, nb, ntg] = counts;
    let mut planes = Vec::with_capacity(3);
    for _ in 0..3 {
        planes.push(read_n(r, nv, |r| r.read_i32::<LE>())?);
    }
    let base = (0..nv)
        .map(|i| [planes[0][i], planes[1][i], planes[2][i]])
        .collect();
    let triangles = read_n(r, nt, |r| {
        Ok([
            r.read_u32::<LE>()?,
            r.read_u32::<LE>()?,
            r.read_u32::<LE>()?,
        ])
    })?;
    let bones = read_n(r, nb, |r| {
        let name = read_str(r)?;
        let parent = r.read_u16::<LE>()?;
        let roll = r.read_f64::<LE>()?;
        let mut sets = [Vec::new(), Vec::new()];
        for set in &mut sets {
            let n = r.read_u32::<LE>()? as usize;
            *set = read_n(r, n, |r| r.read_u32::<LE>())?;
        }
        let [head, tail] = sets;
        Ok(BoneDef {
            name,
            parent: (parent != NO_PARENT).then_some(parent),
            head,
            tail,
            roll,
        })
    })?;
    let targets = read_n(r, ntg, |r| {
        let path = read_str(r)?;
        let key = TargetKey::from_path(&path).ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("unknown target `{path}`"),
            )
        })?;
        let mut planes = Vec::with_capacity(3);
        for _ in 0..3 {
            planes.push(read_n(r, nv, |r| r.read_i16::<LE>())?);
        }
        let offsets = (0..nv)
            .map(|i| [planes[0][i], planes[1][i], planes[2][i]])
            .collect();
        Ok(Target { key, offsets })
    })?;
    let counts = read_n(r, n_skin, |r| r.read_u8())?;
    let mut start = Vec::with_capacity(n_skin + 1);
    start.push(0u32);
    for &c in &counts {
        let last = start[start.len() - 1];
        start.push(last + u32::from(c));
    }
    let total = start[start.len() - 1] as usize;
    let entries = read_n(r, total, |r| Ok((r.read_u16::<LE>()?, r.read_f32::<LE>()?)))?;
    let (joint, weight) = entries.into_iter().unzip();
    Ok(ModelData {
        base,
        n_skin: n_skin as u32,
        triangles,
        targets,
        bones,
        weights: SkinWeights {
            start,
            joint,
            weight,
        },
    })
}

fn read_str(r: &mut &[u8]) -> std::io::Result<String> {
    let n = r.read_u16::<LE>()? as usize;
    let mut buf = vec![0u8; n.min(r.len())];
    r.read_exact(&mut buf)?;
    if buf.len() != n {
        return Err(std::io::ErrorKind::UnexpectedEof.into());
    }
    String::from_utf8(buf).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::macros::{Age, Gender, Race};

    /// A two-bone model over four vertices.
    fn tiny() -> ModelData {
        ModelData {
            base: vec![[0, 0, 0], [100, 0, 0], [0, 100, 0], [0, 0, 100]],
            n_skin: 3,
            triangles: vec![[0, 1, 2]],
            targets: vec![Target {
                key: TargetKey::Race {
                    race: Race::Asian,
                    gender: Gender::Male,
                    age: Age::Old,
                },
                offsets: vec![[1, -2, 3], [0, 0, 0], [-4, 5, -6], [7, 8, 9]],
            }],
            bones: vec![
                BoneDef {
                    name: "root".into(),
                    parent: None,
                    head: vec![0],
                    tail: vec![2, 3],
                    roll: 0.5,
                },
                BoneDef {
                    name: "a".into(),
                    parent: Some(0),
                    head: vec![2],
                    tail: vec![1],
                    roll: -0.1,
                },
            ],
            weights: SkinWeights {
                start: vec![0, 1, 3, 4],
                joint: vec![0, 0, 1, 1],
                weight: vec![1.0, 0.25, 0.75, 1.0],
            },
        }
    }

    #[test]
    fn round_trips_and_is_deterministic() {
        let d = tiny();
        let a = encode(&d).unwrap();
        assert_eq!(a, encode(&d).unwrap());
        assert_eq!(decode(&a).unwrap(), d);
    }

    #[test]
    fn rejects_bad_magic_version_truncation_and_bad_indices() {
        let a = encode(&tiny()).unwrap();
        let mut bad = a.clone();
        bad[0] = b'X';
        assert!(matches!(decode(&bad), Err(BodyError::Asset(_))));
        let mut v2 = a.clone();
        v2[8] = 2;
        assert!(matches!(decode(&v2), Err(BodyError::Asset(m)) if m.contains("version 2")));
        assert!(decode(&a[..a.len() - 3]).is_err());
        let mut d = tiny();
        d.triangles[0][2] = 3; // vertex 3 is not skin
        assert!(encode(&d).is_err());
        let mut d = tiny();
        d.weights.weight[0] = 0.0; // vertex 0 would have no weight
        assert!(encode(&d).is_err());
    }
}
