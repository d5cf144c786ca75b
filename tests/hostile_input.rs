//! Hostile files, each refused with a clear, typed error: a PNG claiming 30000x30000 pixels,
//! an MCAP whose zstd chunk holds a record claiming 2^40 bytes (with and without a summary),
//! an MCAP whose summary indexes point past the file, a GLB whose nodes share children
//! (2^48 root-to-leaf paths), a NIfTI bomb and a NIfTI with a NaN affine, and a PLY element
//! with no property and a huge count.
//!
//! Each test reruns itself in a child process under a 1 GiB address-space limit
//! (`RLIMIT_AS`), with a generous hang guard (the child is killed after 120 s): an
//! allocation the limit refuses aborts the child, and the test fails. The PNG bomb also goes
//! through the live edge agent over loopback Zenoh: the `CameraFrame` gets an `ErrorReport`
//! and the edge goes on serving.

mod support;

use std::io::{Cursor, Write as _};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use same_agents::fuzz::targets::{NIFTI_SROW, glb_container, nifti_header};
use same_edge::ari::AriError;
use same_edge::camera::CameraError;
use same_edge::camera::png::{self, PngError};
use same_edge::mesh_io::{self, Format, MeshError, Units};
use same_recordings::{ReadError, RecordingReader};

/// The child's address-space limit.
const LIMIT_BYTES: u64 = 1 << 30;
/// Set in the child.
const CHILD: &str = "SAME_HOSTILE_CHILD";

/// Runs `body` in a child process of this test binary (the test `name` alone) under
/// [`LIMIT_BYTES`] of address space; fails when the child fails, dies or runs past 120 s.
fn under_address_limit(name: &str, body: impl FnOnce()) {
    if std::env::var_os(CHILD).is_some() {
        same_agents::fuzz::harness::limit_address_space(LIMIT_BYTES).expect("RLIMIT_AS");
        body();
        return;
    }
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .spawn()
        .expect("start the child");
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("{name}: the child hung (killed after 120 s)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        status.success(),
        "{name}: the child failed under RLIMIT_AS = 1 GiB: {status}"
    );
}

/// A PNG chunk: length, type, data, CRC.
fn png_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let mut crc = flate2::Crc::new();
    crc.update(kind);
    crc.update(data);
    out.extend_from_slice(&crc.sum().to_be_bytes());
}

/// A PNG whose header claims 30000x30000 RGB pixels, with 1 MiB of zero rows deflated.
fn png_bomb() -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&30_000u32.to_be_bytes());
    ihdr.extend_from_slice(&30_000u32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    png_chunk(&mut out, b"IHDR", &ihdr);
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    z.write_all(&vec![0u8; 1 << 20]).expect("deflate");
    png_chunk(&mut out, b"IDAT", &z.finish().expect("deflate"));
    png_chunk(&mut out, b"IEND", &[]);
    out
}

#[test]
fn png_claiming_30000_squared_pixels_is_refused_before_decoding() {
    under_address_limit(
        "png_claiming_30000_squared_pixels_is_refused_before_decoding",
        || {
            let bomb = png_bomb();
            let e = png::decode(&bomb, &png::Limits::default()).unwrap_err();
            println!("{e}");
            assert!(matches!(
                e,
                PngError::TooLarge {
                    width: 30_000,
                    height: 30_000,
                    ..
                }
            ));
            // Through a frame: the intrinsics give the size, checked on the header.
            let mut frame = match same_schemas::examples::example(
                same_schemas::MessageKind::Camera,
                &same_schemas::examples::route(),
            ) {
                same_schemas::AnyMessage::Camera(f) => *f,
                _ => unreachable!("the camera example is a camera frame"),
            };
            frame.rgb = same_schemas::ImageData::Compressed {
                format: same_schemas::ImageFormat::Png,
                data: same_schemas::Bytes(bomb),
            };
            let e = same_edge::camera::frame::images(&frame).unwrap_err();
            println!("{e}");
            assert!(matches!(
                e,
                CameraError::Png {
                    image: "colour",
                    source: PngError::TooLarge { .. } | PngError::SizeMismatch { .. }
                }
            ));
        },
    );
}

/// An MCAP record: opcode, length, body.
fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

fn mcap_string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// An MCAP with one zstd chunk whose only record claims 2^40 bytes; with `summary`, a
/// summary section with the chunk's index, at `chunk_offset` when given (else the truth).
fn mcap_with_huge_record(summary: bool, chunk_offset: Option<u64>) -> Vec<u8> {
    let mut out = mcap::MAGIC.to_vec();
    let mut header = Vec::new();
    mcap_string(&mut header, "");
    mcap_string(&mut header, "hostile");
    record(&mut out, 0x01, &header);
    // Inside the chunk: a Message record whose length field claims 2^40 bytes.
    let mut inner = vec![0x05];
    inner.extend_from_slice(&(1u64 << 40).to_le_bytes());
    inner.extend_from_slice(&[0u8; 64]);
    let compressed = zstd::bulk::compress(&inner, 3).expect("zstd");
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&1u64.to_le_bytes());
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes());
    mcap_string(&mut chunk, "zstd");
    chunk.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&compressed);
    let chunk_start = out.len() as u64;
    record(&mut out, 0x06, &chunk);
    let chunk_length = out.len() as u64 - chunk_start;
    record(&mut out, 0x0F, &0u32.to_le_bytes());
    if !summary {
        return out;
    }
    let summary_start = out.len() as u64;
    let mut index = Vec::new();
    index.extend_from_slice(&0u64.to_le_bytes());
    index.extend_from_slice(&1u64.to_le_bytes());
    index.extend_from_slice(&chunk_offset.unwrap_or(chunk_start).to_le_bytes());
    index.extend_from_slice(&chunk_length.to_le_bytes());
    index.extend_from_slice(&0u32.to_le_bytes()); // no message index offsets
    index.extend_from_slice(&0u64.to_le_bytes()); // message index length
    mcap_string(&mut index, "zstd");
    index.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    index.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    record(&mut out, 0x08, &index);
    let mut footer = Vec::new();
    footer.extend_from_slice(&summary_start.to_le_bytes());
    footer.extend_from_slice(&0u64.to_le_bytes());
    footer.extend_from_slice(&0u32.to_le_bytes());
    record(&mut out, 0x02, &footer);
    out.extend_from_slice(mcap::MAGIC);
    out
}

#[test]
fn mcap_record_claiming_2_to_the_40_bytes_is_refused() {
    under_address_limit("mcap_record_claiming_2_to_the_40_bytes_is_refused", || {
        // Without a summary: the reader asks for recovery, and recovery drops the chunk.
        let cut = mcap_with_huge_record(false, None);
        let e = RecordingReader::from_bytes(cut.clone()).unwrap_err();
        println!("{e}");
        assert!(matches!(e, ReadError::NoSummary), "{e:?}");
        let report = same_recordings::recover(&cut, Cursor::new(Vec::new())).expect("recover");
        println!("{report:?}");
        assert_eq!((report.chunks_kept, report.chunks_dropped), (0, 1));
        // With a summary: the summary reads, and the messages are refused by the record limit.
        let whole = mcap_with_huge_record(true, None);
        let reader = RecordingReader::from_bytes(whole.clone()).expect("the summary reads");
        let e = reader.messages().unwrap_err();
        println!("{e}");
        assert!(
            matches!(
                e,
                ReadError::Mcap(mcap::McapError::RecordTooLarge { len, .. }) if len == 1 << 40
            ),
            "{e:?}"
        );
        let report = same_recordings::recover(&whole, Cursor::new(Vec::new())).expect("recover");
        assert_eq!((report.chunks_kept, report.chunks_dropped), (0, 1));
        // The same file read from disk, streamed.
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("hostile.mcap");
        std::fs::write(&path, &whole).expect("write");
        let e = RecordingReader::open(&path)
            .expect("the summary reads")
            .messages()
            .unwrap_err();
        assert!(matches!(
            e,
            ReadError::Mcap(mcap::McapError::RecordTooLarge { .. })
        ));
        let out = dir.path().join("recovered.mcap");
        let report = same_recordings::recover_file(&path, &out).expect("recover");
        assert_eq!(report.chunks_dropped, 1);
    });
}

#[test]
fn mcap_summary_offsets_past_the_file_are_refused() {
    under_address_limit("mcap_summary_offsets_past_the_file_are_refused", || {
        // Past the end, and so close to 2^64 that offset + length overflows.
        for offset in [1u64 << 40, u64::MAX - 4] {
            let e =
                RecordingReader::from_bytes(mcap_with_huge_record(true, Some(offset))).unwrap_err();
            println!("{e}");
            assert!(
                matches!(
                    e,
                    ReadError::BadIndex {
                        what: "a chunk",
                        ..
                    }
                ),
                "{e:?}"
            );
        }
    });
}

/// A GLB whose 48 layers of two nodes each point at both nodes of the next layer: 2^48
/// paths from the root to the leaf layer, whose nodes hold a triangle.
fn glb_dag() -> Vec<u8> {
    const LAYERS: usize = 48;
    let mut nodes = Vec::new();
    for layer in 0..LAYERS {
        for _ in 0..2 {
            nodes.push(if layer + 1 < LAYERS {
                serde_json::json!({"children": [2 * (layer + 1), 2 * (layer + 1) + 1]})
            } else {
                serde_json::json!({"mesh": 0})
            });
        }
    }
    let mut bin = Vec::new();
    for c in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
        "buffers": [{"byteLength": 36}]
    });
    glb_container(&json, &bin)
}

#[test]
fn glb_with_2_to_the_48_paths_is_refused_by_its_visit_count() {
    under_address_limit(
        "glb_with_2_to_the_48_paths_is_refused_by_its_visit_count",
        || {
            let glb = glb_dag();
            assert!(glb.len() < 4096, "a small file: {} bytes", glb.len());
            let e = mesh_io::decode(
                Path::new("dag.glb"),
                Format::Glb,
                &glb,
                Units::M,
                &mesh_io::Limits::DEFAULT,
            )
            .unwrap_err();
            println!("{e}");
            assert!(
                matches!(&e, MeshError::TooLarge { source, .. } if source.what == "node visits"),
                "{e:?}"
            );
        },
    );
}

#[test]
fn nifti_bomb_is_refused_before_decompression() {
    under_address_limit("nifti_bomb_is_refused_before_decompression", || {
        // 4096^3 u8 voxels claimed; 16 MiB of zeros behind it, gzipped to a few KB.
        let mut volume = nifti_header([4096, 4096, 4096], 2, 8, NIFTI_SROW);
        volume.extend(std::iter::repeat_n(0u8, 16 << 20));
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        gz.write_all(&volume).expect("gzip");
        let bomb = gz.finish().expect("gzip");
        let e = same_edge::ari::import::nifti::read_labels_from(
            Path::new("bomb.nii.gz"),
            bomb.as_slice(),
        )
        .unwrap_err();
        println!("{e}");
        assert!(
            matches!(
                e,
                AriError::NiftiTooLarge {
                    dims: [4096, 4096, 4096],
                    ..
                }
            ),
            "{e:?}"
        );
        // Within the cap but cut short: the voxels are streamed, so only what arrives is held.
        let mut cut = nifti_header([1024, 1024, 512], 2, 8, NIFTI_SROW);
        cut.extend(std::iter::repeat_n(1u8, 1 << 20));
        let e =
            same_edge::ari::import::nifti::read_labels_from(Path::new("cut.nii"), cut.as_slice())
                .unwrap_err();
        println!("{e}");
        assert!(matches!(e, AriError::Nifti { .. }), "{e:?}");
    });
}

#[test]
fn nifti_with_a_nan_affine_is_refused() {
    under_address_limit("nifti_with_a_nan_affine_is_refused", || {
        let mut srow = NIFTI_SROW;
        srow[1][1] = f32::NAN;
        let mut volume = nifti_header([2, 2, 2], 2, 8, srow);
        volume.extend([1u8; 8]);
        let e = same_edge::ari::import::nifti::read_labels_from(
            Path::new("nan.nii"),
            volume.as_slice(),
        )
        .unwrap_err();
        println!("{e}");
        assert!(matches!(e, AriError::NiftiAffine { .. }), "{e:?}");
        // The same volume with a finite affine reads.
        let mut volume = nifti_header([2, 2, 2], 2, 8, NIFTI_SROW);
        volume.extend([1u8; 8]);
        let labels =
            same_edge::ari::import::nifti::read_labels_from(Path::new("ok.nii"), volume.as_slice())
                .expect("a finite affine reads");
        assert_eq!(labels.dims(), [2, 2, 2]);
    });
}

#[test]
fn ply_element_with_no_property_and_a_huge_count_is_refused() {
    under_address_limit(
        "ply_element_with_no_property_and_a_huge_count_is_refused",
        || {
            let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement junk 18446744073709551615\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
            let e = mesh_io::decode(
                Path::new("zero.ply"),
                Format::Ply,
                ply,
                Units::M,
                &mesh_io::Limits::DEFAULT,
            )
            .unwrap_err();
            println!("{e}");
            assert!(
                matches!(&e, MeshError::Parse { reason, .. } if reason.contains("has no property")),
                "{e:?}"
            );
        },
    );
}

/// The PNG bomb through the live path: a `CameraFrame` on a session's key gets an
/// `ErrorReport` from the edge's camera stage, and the edge then observes a valid frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn png_bomb_camera_frame_gets_an_error_report_and_the_edge_keeps_serving() {
    use std::sync::Arc;

    use same_agents::edge_agent::{EdgeAgent, EdgeConfig};
    use same_agents::edge_camera::CameraFront;
    use same_agents::edge_stages::EdgeStages;
    use same_agents::runtime::Mode;
    use same_edge::body::BodyModel;
    use same_edge::synth::{SceneOptions, Sex, SubjectSpec, render, shape_subject};
    use same_schemas::{
        AgentId, AnyMessage, Bytes, CameraFrame, ImageData, ImageFormat, KeyFilter, Route, now_ns,
    };
    use support::{endpoint, free_port, open};

    use same_schemas::local::{FETCH_MODELS, models_dir, require};
    let models = models_dir();
    if require(
        models.join("blazepose/pose_landmark_full.tflite"),
        FETCH_MODELS,
    )
    .is_none()
    {
        return;
    }
    let port = free_port();
    let edge_bus = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let bus = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let agent = EdgeAgent::new(
        edge_bus,
        Arc::new(EdgeStages::committed().expect("stages")),
        "site-h".parse().expect("id"),
        "bed-1".parse().expect("id"),
        AgentId::new("edge-h-1").expect("id"),
        EdgeConfig::default(),
    )
    .await
    .expect("edge agent")
    .with_camera(CameraFront::load(&models).expect("camera"), None);
    let support::InProcess {
        stop: stop_tx,
        task: edge,
    } = support::run_edge(agent).await;
    let seen = bus
        .subscribe::<AnyMessage>(&KeyFilter::all())
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_millis(500)).await;

    let route = |session: &str| Route {
        site: "site-h".parse().expect("id"),
        bed: "bed-1".parse().expect("id"),
        session: session.parse().expect("id"),
    };
    let model = BodyModel::committed().expect("body model");
    let subject =
        shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.62, 22.0)).expect("subject");
    let rendered = render(&model, &subject, &SceneOptions::default()).expect("render");

    // The bomb: the rendered frame with its colour image replaced by the PNG bomb.
    let bombed = route("s-bomb");
    let mut frame: CameraFrame =
        rendered.to_camera_frame(bus.envelope(bombed.clone(), []), now_ns());
    frame.rgb = ImageData::Compressed {
        format: ImageFormat::Png,
        data: Bytes(png_bomb()),
    };
    bus.publish(&frame).await.expect("publish the bomb");
    let wait = async {
        loop {
            let r = seen.recv().await.expect("subscriber open");
            if r.key.session == bombed.session
                && let AnyMessage::Error(e) = r.message
            {
                return e;
            }
        }
    };
    let report = tokio::time::timeout(Duration::from_secs(120), wait)
        .await
        .expect("an error report in time");
    println!("{}", report.text);
    assert_eq!(report.stage.as_deref(), Some("camera"));
    assert_eq!(report.message_id, Some(frame.envelope.message_id.clone()));
    assert!(
        report.text.contains("30000x30000"),
        "the report names the claimed size: {}",
        report.text
    );

    // The edge keeps serving: a valid frame on another session becomes an observation.
    let good = route("s-good");
    let frame: CameraFrame = rendered.to_camera_frame(bus.envelope(good.clone(), []), now_ns());
    bus.publish(&frame).await.expect("publish a valid frame");
    let wait = async {
        loop {
            let r = seen.recv().await.expect("subscriber open");
            if r.key.session == good.session {
                match r.message {
                    AnyMessage::Observation(o) => return o,
                    AnyMessage::Error(e) => panic!("the valid frame was refused: {}", e.text),
                    _ => {}
                }
            }
        }
    };
    let observation = tokio::time::timeout(Duration::from_secs(120), wait)
        .await
        .expect("an observation in time");
    assert_eq!(
        observation.camera_message,
        Some(frame.envelope.message_id.clone())
    );
    let _ = stop_tx.send(());
    edge.await.expect("edge task").expect("edge stops cleanly");
}

/// The CI smoke of `same bench fuzz`: every target in workers under RLIMIT_AS, 10 000
/// inputs each except the slow MCAP and TFLite targets (2 000 each; see
/// `docs/results/fuzz.md`); no panic, abort or hang, the counts add up, the seeds decode and
/// the workers stay under 512 MiB. `SAME_FUZZ_SMOKE_ITERATIONS` sets one count for all.
#[test]
fn fuzz_smoke_every_target() {
    use same_agents::fuzz::Target;
    let crashes = tempfile::tempdir().expect("tempdir");
    for target in Target::all() {
        let iterations: u64 = std::env::var("SAME_FUZZ_SMOKE_ITERATIONS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(match target {
                Target::Mcap | Target::Tflite => 2_000,
                _ => 10_000,
            });
        let out = Command::new(env!("CARGO_BIN_EXE_same"))
            .args(["bench", "fuzz", "--json", "--seed", "19"])
            .args(["--target", &target.to_string()])
            .args(["--iterations", &iterations.to_string()])
            .arg("--crash-dir")
            .arg(crashes.path())
            .output()
            .expect("run same bench fuzz");
        let stdout = String::from_utf8_lossy(&out.stdout);
        println!("{stdout}");
        let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
            panic!(
                "{target}: one JSON report ({e}): {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
        let n = |k: &str| r[k].as_u64().unwrap_or(u64::MAX);
        assert_eq!(n("iterations"), iterations, "{r}");
        assert_eq!(
            n("accepted") + n("refused") + n("panics") + n("aborts") + n("timeouts"),
            iterations,
            "{r}"
        );
        assert_eq!((n("panics"), n("aborts"), n("timeouts")), (0, 0, 0), "{r}");
        assert!(n("accepted") > 0, "the unmutated seeds decode: {r}");
        assert!(n("refused") > 0, "mutations are refused: {r}");
        assert!(n("peak_rss_bytes") < 512 << 20, "{r}");
        assert!(out.status.success(), "{target}");
    }
}

/// The cube as a GLB whose JSON `edit` changes first.
fn glb_edited(edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let mut bin = Vec::new();
    for c in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    for i in [0u32, 1, 2] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let mut json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": 1, "componentType": 5125, "count": 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 12}
        ],
        "buffers": [{"byteLength": 48}]
    });
    edit(&mut json);
    glb_container(&json, &bin)
}

/// The inputs `same bench fuzz` found crashing a decoder, each refused with an error now.
#[test]
fn fuzz_findings_are_refused() {
    under_address_limit("fuzz_findings_are_refused", || {
        // MCAP: a metadata map whose last pair runs past the map; the mcap crate read the
        // next bytes as a string length and allocated 1.8 GB (an abort under RLIMIT_AS).
        let found = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/data/fuzz/mcap-metadata-map-pair-past-the-map.mcap");
        let bytes = std::fs::read(&found).expect("the committed input");
        let read = RecordingReader::from_bytes(bytes.clone()).and_then(|r| r.messages());
        let e = read.unwrap_err();
        println!("{e}");
        assert!(matches!(e, ReadError::Bounds(_)), "{e:?}");
        let report = same_recordings::recover(&bytes, Cursor::new(Vec::new())).expect("recover");
        println!("{report:?}");
        assert!(report.bytes_dropped > 0);

        // GLB: what the gltf crate took on trust and panicked on.
        let valid = glb_edited(|_| {});
        let decode = |bytes: &[u8]| {
            mesh_io::decode(
                Path::new("found.glb"),
                Format::Glb,
                bytes,
                Units::M,
                &mesh_io::Limits::DEFAULT,
            )
        };
        decode(&valid).expect("the unedited GLB reads");
        let mut short_length = valid.clone();
        short_length[8..12].copy_from_slice(&4u32.to_le_bytes());
        let cases = [
            ("a header length shorter than the header", short_length),
            (
                "an attribute naming a missing accessor",
                glb_edited(|j| {
                    j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 7.into()
                }),
            ),
            (
                "an accessor of no element",
                glb_edited(|j| j["accessors"][0]["count"] = 0.into()),
            ),
            (
                "float indices",
                glb_edited(|j| j["accessors"][1]["componentType"] = 5126.into()),
            ),
            (
                "a stride shorter than its element",
                glb_edited(|j| j["bufferViews"][0]["byteStride"] = 4.into()),
            ),
        ];
        for (what, bytes) in cases {
            let e = decode(&bytes).unwrap_err();
            println!("{what}: {e}");
            assert!(matches!(e, MeshError::Parse { .. }), "{what}: {e:?}");
        }
    });
}
