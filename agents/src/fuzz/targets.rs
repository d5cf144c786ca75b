//! The fuzz targets: each decoder SAMe runs on untrusted bytes, called exactly as the
//! product calls it, and its valid seeds, made by the project's own writers where it has one.

use std::fmt;
use std::io::Cursor;
use std::path::Path;
use std::str::FromStr;

use same_edge::camera::png;
use same_edge::mesh_io::{self, Format, Units};
use same_recordings::{RecordingMetadata, RecordingReader, RecordingWriter, WriterOptions};
use same_schemas::{AnyMessage, MessageKey, MessageKind, cdr, examples};

/// A decoder under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Camera PNG ([`png::decode`], the live `CameraFrame` path).
    Png,
    /// A recording: the reader (summary, every message, metadata, attachments) and `recover`.
    Mcap,
    /// A mesh file ([`mesh_io::decode`]).
    Mesh(Format),
    /// A NIfTI-1 label map ([`same_edge::ari::import::nifti::read_labels_from`]).
    Nifti,
    /// A TFLite model: the flatbuffer reader and the interpreter's checks.
    Tflite,
    /// ROS 2 CDR (`PoseArray`, `Image`) through [`cdr::decode`].
    Cdr,
    /// A JSON message of one kind through [`AnyMessage::decode`] (decode and validate).
    Json(MessageKind),
}

impl Target {
    /// Every target, in the order `same bench fuzz --target all` runs them.
    pub fn all() -> Vec<Target> {
        let mut out = vec![
            Target::Png,
            Target::Mcap,
            Target::Mesh(Format::Glb),
            Target::Nifti,
            Target::Mesh(Format::Ply),
            Target::Mesh(Format::Obj),
            Target::Mesh(Format::Stl),
            Target::Tflite,
            Target::Cdr,
        ];
        out.extend(MessageKind::ALL.into_iter().map(Target::Json));
        out
    }

    /// Whether the seeds are JSON messages (mutated as values).
    pub fn is_json(self) -> bool {
        matches!(self, Target::Json(_))
    }
}

impl fmt::Display for Target {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Target::Png => f.write_str("png"),
            Target::Mcap => f.write_str("mcap"),
            Target::Mesh(Format::Glb) => f.write_str("glb"),
            Target::Mesh(Format::Ply) => f.write_str("ply"),
            Target::Mesh(Format::Obj) => f.write_str("obj"),
            Target::Mesh(Format::Stl) => f.write_str("stl"),
            Target::Nifti => f.write_str("nifti"),
            Target::Tflite => f.write_str("tflite"),
            Target::Cdr => f.write_str("cdr"),
            Target::Json(kind) => write!(f, "json-{}", kind.as_str()),
        }
    }
}

/// A `--target` that names no target.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown fuzz target `{0}` (png, mcap, glb, nifti, ply, obj, stl, tflite, cdr, json-<kind>)"
)]
pub struct UnknownTarget(pub String);

impl FromStr for Target {
    type Err = UnknownTarget;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Target::all()
            .into_iter()
            .find(|t| t.to_string() == s)
            .ok_or_else(|| UnknownTarget(s.to_owned()))
    }
}

/// What a decoder made of an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Decoded.
    Accepted,
    /// Refused with an error.
    Refused,
}

/// Runs `target`'s decoder on `bytes`; `seed_index` picks the message type where a target
/// has several (CDR).
pub fn decode(target: Target, bytes: &[u8], seed_index: usize) -> Verdict {
    let ok = match target {
        Target::Png => png::decode(bytes, &png::Limits::default()).is_ok(),
        Target::Mcap => {
            let read = RecordingReader::from_bytes(bytes.to_vec()).and_then(|r| {
                let _ = r.summary();
                r.messages()?;
                r.metadata()?;
                r.attachments()
            });
            let recovered = same_recordings::recover(bytes, Cursor::new(Vec::new()));
            read.is_ok() && recovered.is_ok()
        }
        Target::Mesh(format) => mesh_io::decode(
            Path::new("fuzz-input"),
            format,
            bytes,
            Units::M,
            &mesh_io::Limits::DEFAULT,
        )
        .is_ok(),
        Target::Nifti => {
            same_edge::ari::import::nifti::read_labels_from(Path::new("fuzz-input"), bytes).is_ok()
        }
        Target::Tflite => same_edge::camera::tflite::schema::decode(bytes)
            .and_then(same_edge::camera::tflite::Interpreter::new)
            .is_ok(),
        Target::Cdr => match seed_index % 2 {
            0 => cdr::decode::<cdr::PoseArray>(bytes).is_ok(),
            _ => cdr::decode::<cdr::Image>(bytes).is_ok(),
        },
        Target::Json(kind) => AnyMessage::decode(kind, bytes).is_ok(),
    };
    if ok {
        Verdict::Accepted
    } else {
        Verdict::Refused
    }
}

/// The seed an input of `target` starts from, of `n`: uniform, except that the TFLite
/// target takes the generated one-operator model (seed 0) fifteen times in sixteen, since
/// each BlazePose model is megabytes.
pub fn pick_seed(target: Target, rng: &mut impl rand::RngCore, n: usize) -> usize {
    use rand::Rng as _;
    if target == Target::Tflite && n > 1 && rng.random_ratio(15, 16) {
        0
    } else {
        rng.random_range(0..n)
    }
}

/// The valid seeds of `target`. `models_dir` holds the BlazePose models
/// (`<models>/blazepose/*.tflite`), used as TFLite seeds when present.
pub fn seeds(target: Target, models_dir: &Path) -> anyhow::Result<Vec<Vec<u8>>> {
    Ok(match target {
        Target::Png => png_seeds()?,
        Target::Mcap => vec![mcap_seed(1 << 20)?, mcap_seed(4096)?],
        Target::Mesh(format) => mesh_seeds(format),
        Target::Nifti => nifti_seeds()?,
        Target::Tflite => tflite_seeds(models_dir),
        Target::Cdr => cdr_seeds()?,
        Target::Json(kind) => {
            vec![examples::example(kind, &examples::route()).encode()?]
        }
    })
}

/// A small colour PNG, a grey + alpha one and a 16-bit depth one, by the synth writers.
fn png_seeds() -> anyhow::Result<Vec<Vec<u8>>> {
    use same_edge::synth::png as write;
    let dir = tempfile::tempdir()?;
    let (w, h) = (7u32, 5u32);
    let rgb: Vec<[u8; 3]> = (0..w * h).map(|i| [i as u8, (i * 7) as u8, 200]).collect();
    let depth: Vec<u16> = (0..w * h).map(|i| 500 + i as u16 * 13).collect();
    let grey: Vec<u8> = (0..w * h).map(|i| (i * 5) as u8).collect();
    write::write_rgb(&dir.path().join("rgb.png"), w, h, &rgb)?;
    write::write_depth_mm(&dir.path().join("depth.png"), w, h, &depth)?;
    write::write_grey(&dir.path().join("grey.png"), w, h, &grey)?;
    ["rgb.png", "depth.png", "grey.png"]
        .iter()
        .map(|n| Ok(std::fs::read(dir.path().join(n))?))
        .collect()
}

/// A recording by the recordings writer: every example message, an attachment, metadata
/// and an undecoded payload, in chunks of `chunk_size_bytes`.
fn mcap_seed(chunk_size_bytes: u64) -> anyhow::Result<Vec<u8>> {
    let metadata = RecordingMetadata {
        same_version: env!("CARGO_PKG_VERSION").into(),
        host: "fuzz".into(),
        assets: Vec::new(),
        config: [("zenoh.mode".to_owned(), "peer".to_owned())].into(),
    };
    let mut writer = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &metadata,
        WriterOptions {
            chunk_size_bytes,
            ..WriterOptions::default()
        },
    )?;
    writer.attach_config("same.toml", "application/toml", b"[recorder]\n", 1)?;
    let route = examples::route();
    for (i, message) in examples::all(&route)
        .into_iter()
        .filter(|m| m.kind() != MessageKind::Camera)
        .enumerate()
    {
        let key = MessageKey::for_route(&route, message.kind());
        writer.write(&key, &message, 1_000 + i as u64)?;
    }
    let key = MessageKey::for_route(&route, MessageKind::Complaint).to_string();
    writer.write_undecoded(&key, b"{not json", 99_000)?;
    Ok(writer.finish()?.into_inner())
}

/// A unit cube: 8 corners, 12 outward triangles.
fn cube() -> ([[f32; 3]; 8], [[u32; 3]; 12]) {
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    let t = [
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    (v, t)
}

/// The cube in `format`: GLB (with a shared child node), PLY (ascii and binary), OBJ,
/// STL (ascii and binary).
fn mesh_seeds(format: Format) -> Vec<Vec<u8>> {
    let (v, t) = cube();
    match format {
        Format::Glb => vec![glb(&v, &t)],
        Format::Ply => {
            let header = |encoding: &str| {
                format!(
                    "ply\nformat {encoding} 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n"
                )
            };
            let mut ascii = header("ascii");
            for p in &v {
                ascii.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
            }
            for f in &t {
                ascii.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
            }
            let mut binary = header("binary_little_endian").into_bytes();
            for p in &v {
                p.iter()
                    .for_each(|c| binary.extend_from_slice(&c.to_le_bytes()));
            }
            for f in &t {
                binary.push(3);
                f.iter()
                    .for_each(|i| binary.extend_from_slice(&(*i as i32).to_le_bytes()));
            }
            vec![ascii.into_bytes(), binary]
        }
        Format::Obj => {
            let mut obj = String::from("o cube\n");
            for p in &v {
                obj.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
            }
            for f in &t {
                obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
            }
            obj.push_str("f 1 2 3 4\n");
            vec![obj.into_bytes()]
        }
        Format::Stl => {
            let mut ascii = String::from("solid cube\n");
            let mut binary = vec![0u8; 80];
            binary.extend_from_slice(&(t.len() as u32).to_le_bytes());
            for f in &t {
                ascii.push_str(" facet normal 0 0 0\n  outer loop\n");
                binary.extend_from_slice(&[0u8; 12]);
                for &i in f {
                    let p = v[i as usize];
                    ascii.push_str(&format!("   vertex {} {} {}\n", p[0], p[1], p[2]));
                    p.iter()
                        .for_each(|c| binary.extend_from_slice(&c.to_le_bytes()));
                }
                ascii.push_str("  endloop\n endfacet\n");
                binary.extend_from_slice(&[0, 0]);
            }
            ascii.push_str("endsolid cube\n");
            vec![ascii.into_bytes(), binary]
        }
    }
}

/// A GLB of the cube: one mesh, a root node with two children that share a grandchild.
pub fn glb(v: &[[f32; 3]], t: &[[u32; 3]]) -> Vec<u8> {
    let mut bin = Vec::new();
    v.iter()
        .flatten()
        .for_each(|c| bin.extend_from_slice(&c.to_le_bytes()));
    let positions_len = bin.len();
    t.iter()
        .flatten()
        .for_each(|i| bin.extend_from_slice(&i.to_le_bytes()));
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"children": [1, 2]},
            {"children": [3], "translation": [1.0, 0.0, 0.0]},
            {"children": [3], "scale": [-1.0, 1.0, 1.0]},
            {"mesh": 0}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": v.len(), "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]},
            {"bufferView": 1, "componentType": 5125, "count": t.len() * 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": positions_len},
            {"buffer": 0, "byteOffset": positions_len, "byteLength": bin.len() - positions_len}
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    glb_container(&json, &bin)
}

/// A GLB container of `json` and `bin` ([`same_edge::mesh_io::glb::container`]).
pub fn glb_container(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    same_edge::mesh_io::glb::container(&serde_json::to_vec(json).unwrap_or_default(), bin)
}

/// A NIfTI-1 single-file header (348 bytes, little-endian) and its 4-byte extension flag.
/// `dims` in voxels, `datatype` a NIfTI code (2 = u8, 4 = i16, 512 = u16, 8 = i32),
/// `srow` the sform rows (millimetres).
pub fn nifti_header(dims: [u16; 3], datatype: i16, bitpix: i16, srow: [[f32; 4]; 3]) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    let put =
        |h: &mut Vec<u8>, at: usize, bytes: &[u8]| h[at..at + bytes.len()].copy_from_slice(bytes);
    put(&mut h, 0, &348i32.to_le_bytes());
    let dim = [3, dims[0], dims[1], dims[2], 1, 1, 1, 1];
    for (k, d) in dim.iter().enumerate() {
        put(&mut h, 40 + 2 * k, &(*d as i16).to_le_bytes());
    }
    put(&mut h, 70, &datatype.to_le_bytes());
    put(&mut h, 72, &bitpix.to_le_bytes());
    let pixdim = [1.0f32, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    for (k, p) in pixdim.iter().enumerate() {
        put(&mut h, 76 + 4 * k, &p.to_le_bytes());
    }
    put(&mut h, 108, &352f32.to_le_bytes());
    put(&mut h, 112, &1f32.to_le_bytes());
    h[123] = 2; // xyzt_units: millimetres
    put(&mut h, 252, &1i16.to_le_bytes()); // qform_code
    put(&mut h, 254, &1i16.to_le_bytes()); // sform_code
    for (row, values) in srow.iter().enumerate() {
        for (k, x) in values.iter().enumerate() {
            put(&mut h, 280 + 16 * row + 4 * k, &x.to_le_bytes());
        }
    }
    put(&mut h, 344, b"n+1\0");
    h
}

/// The identity sform at 2 mm voxels.
pub const NIFTI_SROW: [[f32; 4]; 3] = [
    [2.0, 0.0, 0.0, -10.0],
    [0.0, 2.0, 0.0, 5.0],
    [0.0, 0.0, 2.0, 0.0],
];

/// Small label maps: u8 plain and gzipped, i16.
fn nifti_seeds() -> anyhow::Result<Vec<Vec<u8>>> {
    use std::io::Write as _;
    let dims = [6u16, 5, 4];
    let n = 6 * 5 * 4;
    let mut u8_volume = nifti_header(dims, 2, 8, NIFTI_SROW);
    u8_volume.extend((0..n).map(|i| (i % 5) as u8));
    let mut i16_volume = nifti_header(dims, 4, 16, NIFTI_SROW);
    (0..n).for_each(|i| i16_volume.extend_from_slice(&((i % 7) as i16).to_le_bytes()));
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(&u8_volume)?;
    Ok(vec![u8_volume, gz.finish()?, i16_volume])
}

/// The BlazePose models when present (`<models>/blazepose`), else none: the generated
/// one-operator model is always a seed.
fn tflite_seeds(models_dir: &Path) -> Vec<Vec<u8>> {
    let mut out = vec![same_edge::camera::tflite::write::one_op_model(0)];
    let dir = models_dir.join(same_edge::camera::MODEL_DIR_NAME);
    for name in ["pose_detection.tflite", "pose_landmark_full.tflite"] {
        if let Ok(bytes) = std::fs::read(dir.join(name)) {
            out.push(bytes);
        }
    }
    out
}

/// A `PoseArray` of two poses and a 4x3 `mono8` image, CDR-encoded.
fn cdr_seeds() -> anyhow::Result<Vec<Vec<u8>>> {
    let header = cdr::Header {
        stamp: cdr::Time::from_ns(1_700_000_000_123_456_789),
        frame_id: "camera".into(),
    };
    let pose = cdr::Pose {
        position: cdr::Point {
            x: 0.1,
            y: -0.2,
            z: 0.9,
        },
        orientation: cdr::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    let poses = cdr::PoseArray {
        header: header.clone(),
        poses: vec![pose, pose],
    };
    let image = cdr::Image {
        header,
        height: 3,
        width: 4,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 4,
        data: (0..12).collect(),
    };
    Ok(vec![cdr::encode(&poses)?, cdr::encode(&image)?])
}
