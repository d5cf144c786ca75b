//! Tamper-evident recordings through the real `same` binary: `same deploy keygen`, a demo
//! session recorded over loopback Zenoh and signed by the recorder, then `inspect`, `audit
//! --trust`, `export` and `recover` on the good file, on a flipped bit, a consistent edit
//! with the CRCs recomputed, a cut file and a file that is not MCAP; each with its own exit
//! code. The Python check (`tests/python/verify_chain.py`, hashlib and `cryptography`)
//! verifies the chain and signature independently, and fails on the edited file.

mod demo_session;
mod support;

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use same_agents::demo;
use same_recordings::{PublicKey, RecorderKey};
use support::python;

fn same(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_same"))
        .args(args)
        .output()
        .expect("run same")
}

fn same_str(args: &[&str]) -> Output {
    let a: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
    same(&a)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A demo session (lexical CSG, one complaint) recorded into `dir`, signed with `key`; its
/// file.
fn signed_demo(dir: &Path, key: RecorderKey) -> PathBuf {
    demo_session::session_file(&demo_session::run_signed(
        dir,
        &demo::COMPLAINTS[..1],
        Some(key),
    ))
}

/// The file rewritten with every message payload edited, CRCs and indexes recomputed.
fn consistent_edit(bytes: &[u8], from: &str, to: &str) -> Vec<u8> {
    use mcap::records::Record;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(Cursor::new(Vec::new()))
        .expect("writer");
    for r in mcap::read::ChunkFlattener::new(bytes).expect("flatten") {
        match r.expect("record") {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .expect("schema");
            }
            Record::Channel(c) => {
                w.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .expect("channel");
            }
            Record::Message { header, data } => {
                let edited = String::from_utf8_lossy(&data).replace(from, to);
                w.write_to_known_channel(&header, edited.as_bytes())
                    .expect("message");
            }
            Record::Metadata(m) => w.write_metadata(&m).expect("metadata"),
            Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .expect("attachment"),
            _ => {}
        }
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

/// The session's messages of `file` re-recorded into two signed files of the session in
/// `dir`, split after the first target: the edge outputs land in the second file, their
/// observation and target in the first.
fn split_session(file: &Path, dir: &Path, key: RecorderKey) -> Vec<PathBuf> {
    use same_recordings::{RecordingReader, RotatingWriter, RotationPolicy, WriterOptions};
    std::fs::create_dir_all(dir).expect("dir");
    let reader = RecordingReader::open(file).expect("read");
    let mut w = RotatingWriter::new(
        RotationPolicy {
            dir: dir.to_path_buf(),
            prefix: "split".into(),
            max_file_bytes: u64::MAX,
            idle_close_ns: u64::MAX,
        },
        reader.metadata().expect("metadata"),
        WriterOptions::default(),
        None,
    )
    .expect("writer")
    .with_signing_key(Some(key));
    let mut split = false;
    for m in reader.messages().expect("messages") {
        let Some(k) = m.key.clone() else { continue };
        if k.session.as_str() == same_schemas::ids::NOT_APPLICABLE {
            continue;
        }
        w.write_received(&m.topic, &m.payload, m.log_time_ns)
            .expect("write");
        if !split && k.kind == same_schemas::MessageKind::Target {
            w.close_session(&k.session).expect("close");
            split = true;
        }
    }
    let files = w.finish().expect("finish");
    assert_eq!(files.len(), 2, "{files:?}");
    files
}

/// `verify_chain.py FILE --trust HEX`: its success and JSON.
fn python_verify(python: &Path, file: &Path, trust: &PublicKey) -> (bool, serde_json::Value) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/verify_chain.py");
    let out = Command::new(python)
        .arg(script)
        .arg(file)
        .args(["--trust", &trust.to_hex()])
        .output()
        .expect("run python");
    let value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("JSON from verify_chain.py ({e}): {}", text(&out)));
    (out.status.success(), value)
}

#[test]
fn keygen_writes_a_private_key_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = same(&[
        "deploy".as_ref(),
        "keygen".as_ref(),
        "--out".as_ref(),
        dir.path().as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let key = RecorderKey::load(&dir.path().join("recorder.key")).expect("the key loads");
    let public = PublicKey::load(&dir.path().join("recorder.pub")).expect("the public key");
    assert_eq!(key.public(), public);
    assert!(text(&out).contains(&public.fingerprint()), "{}", text(&out));
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = std::fs::metadata(dir.path().join("recorder.key"))
            .expect("meta")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
    }
    let again = same(&[
        "deploy".as_ref(),
        "keygen".as_ref(),
        "--out".as_ref(),
        dir.path().as_os_str(),
    ]);
    assert!(
        !again.status.success(),
        "a second keygen must not replace the key"
    );
    assert_eq!(
        RecorderKey::load(&dir.path().join("recorder.key"))
            .expect("still loads")
            .public(),
        public
    );
}

#[test]
fn a_signed_recording_through_inspect_audit_export_recover_and_python() {
    let dir = tempfile::tempdir().expect("tempdir");
    let keys = dir.path().join("keys");
    let out = same(&[
        "deploy".as_ref(),
        "keygen".as_ref(),
        "--out".as_ref(),
        keys.as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let key = RecorderKey::load(&keys.join("recorder.key")).expect("key");
    let pubfile = keys.join("recorder.pub");
    let file = signed_demo(&dir.path().join("rec"), key.clone());
    let bytes = std::fs::read(&file).expect("read");

    // inspect: the signature state, exit 0.
    let out = same(&["inspect".as_ref(), file.as_os_str()]);
    assert!(out.status.success(), "{}", text(&out));
    let fp = key.public().fingerprint();
    assert!(
        text(&out).contains(&format!("signature: signed by ed25519 {fp}")),
        "{}",
        text(&out)
    );

    // audit --trust the key: verified, then re-run and reproduced.
    let audit = |f: &Path, trust: &Path| {
        same(&[
            "audit".as_ref(),
            f.as_os_str(),
            "--method".as_ref(),
            "lexical".as_ref(),
            "--trust".as_ref(),
            trust.as_os_str(),
        ])
    };
    let out = audit(&file, &pubfile);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(
        text(&out).contains("trust: signed by a trusted key"),
        "{}",
        text(&out)
    );
    assert!(text(&out).contains("PASS"), "{}", text(&out));

    // Another trusted key: exit 5, not re-run.
    let other = dir.path().join("other");
    assert!(
        same(&[
            "deploy".as_ref(),
            "keygen".as_ref(),
            "--out".as_ref(),
            other.as_os_str()
        ])
        .status
        .success()
    );
    let out = audit(&file, &other.join("recorder.pub"));
    assert_eq!(out.status.code(), Some(5), "{}", text(&out));
    assert!(text(&out).contains("NOT TRUSTED"), "{}", text(&out));

    // A flipped bit inside a chunk: inspect and audit say corrupt at which chunk, exit 3.
    let summary = mcap::Summary::read(&bytes).expect("read").expect("summary");
    let chunk = &summary.chunk_indexes[0];
    let mut flipped = bytes.clone();
    flipped[(chunk.chunk_start_offset + chunk.chunk_length / 2) as usize] ^= 0x08;
    let bad = dir.path().join("flipped.mcap");
    std::fs::write(&bad, &flipped).expect("write");
    let out = same(&["inspect".as_ref(), bad.as_os_str()]);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out));
    let expected = format!("corrupt at chunk 0 (offset {})", chunk.chunk_start_offset);
    assert!(text(&out).contains(&expected), "{}", text(&out));
    let out = audit(&bad, &pubfile);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out));
    assert!(text(&out).contains(&expected), "{}", text(&out));
    assert!(!text(&out).contains("MISMATCH"), "{}", text(&out));
    let export = dir.path().join("export");
    let out = same(&[
        "export".as_ref(),
        bad.as_os_str(),
        "--out".as_ref(),
        export.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out));
    assert!(!export.exists(), "nothing exported from a corrupt file");

    // A consistent edit of the complaint and everything quoting it, CRCs recomputed: exit 4.
    let complaint = demo::COMPLAINTS[0];
    let edited_bytes = consistent_edit(
        &bytes,
        complaint,
        "No complaint at all: send the patient home",
    );
    let edited = dir.path().join("edited.mcap");
    std::fs::write(&edited, &edited_bytes).expect("write");
    let out = audit(&edited, &pubfile);
    assert_eq!(out.status.code(), Some(4), "{}", text(&out));
    assert!(text(&out).contains("SIGNATURE INVALID"), "{}", text(&out));
    assert!(
        text(&out).contains("the chain breaks at record"),
        "{}",
        text(&out)
    );
    let out = same(&[
        "audit".as_ref(),
        edited.as_os_str(),
        "--method".as_ref(),
        "lexical".as_ref(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(4),
        "without --trust too: {}",
        text(&out)
    );

    // A cut file points to `same recover`; recover keeps the signed prefix and never writes
    // over its input.
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let out = same(&["inspect".as_ref(), cut.as_os_str()]);
    assert_eq!(out.status.code(), Some(3), "{}", text(&out));
    assert!(text(&out).contains("same recover"), "{}", text(&out));
    let out = same(&[
        "recover".as_ref(),
        cut.as_os_str(),
        "--out".as_ref(),
        cut.as_os_str(),
    ]);
    assert!(!out.status.success(), "{}", text(&out));
    assert_eq!(
        std::fs::read(&cut).expect("read"),
        &bytes[..bytes.len() * 2 / 3]
    );
    let fixed = dir.path().join("fixed.mcap");
    let out = same(&[
        "recover".as_ref(),
        cut.as_os_str(),
        "--out".as_ref(),
        fixed.as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let out = same(&["inspect".as_ref(), fixed.as_os_str()]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("UNSIGNED"), "{}", text(&out));
    assert_eq!(audit(&fixed, &pubfile).status.code(), Some(5));

    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"\x89MCAP0\r\n").expect("write");
    let out = same(&[
        "recover".as_ref(),
        junk.as_os_str(),
        "--out".as_ref(),
        junk.as_os_str(),
    ]);
    assert!(!out.status.success(), "{}", text(&out));
    assert_eq!(std::fs::read(&junk).expect("read"), b"\x89MCAP0\r\n");
    let out = same(&["recover".as_ref(), junk.as_os_str()]);
    assert!(!out.status.success(), "an 8-byte file: {}", text(&out));
    let text_file = dir.path().join("notes.txt");
    std::fs::write(&text_file, "not a recording").expect("write");
    let out = same_str(&[
        "recover",
        &text_file.display().to_string(),
        "--out",
        &text_file.display().to_string(),
    ]);
    assert!(!out.status.success());
    assert_eq!(
        std::fs::read_to_string(&text_file).expect("read"),
        "not a recording"
    );

    // A session that spans two files: the audit of the second reads the first's inputs,
    // and follows the chain back to it.
    let split = dir.path().join("split");
    let two = split_session(&file, &split, key.clone());
    let out = audit(&two[1], &pubfile);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    assert!(
        text(&out).contains("inputs also from the session's earlier file"),
        "{}",
        text(&out)
    );
    assert!(
        text(&out).contains("session chain: intact"),
        "{}",
        text(&out)
    );
    std::fs::remove_file(&two[0]).expect("remove");
    let out = audit(&two[1], &pubfile);
    assert_eq!(out.status.code(), Some(4), "{}", text(&out));
    assert!(
        text(&out).contains("session chain: BROKEN"),
        "{}",
        text(&out)
    );

    // The independent check: good file passes, edited file fails.
    if let Some(python) = python() {
        let (ok, v) = python_verify(&python, &file, &key.public());
        assert!(ok, "{v}");
        assert_eq!(v["state"], "signed", "{v}");
        assert_eq!(v["fingerprint"], fp.as_str());
        let (ok, v) = python_verify(&python, &edited, &key.public());
        assert!(!ok, "the Python check passed an edited file: {v}");
        assert_eq!(v["state"], "invalid", "{v}");
        let (ok, v) = python_verify(&python, &bad, &key.public());
        assert!(!ok);
        assert_eq!(v["state"], "corrupt", "{v}");
    }
}
