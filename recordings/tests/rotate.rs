//! Rotation: a new file per session and past the size limit, never overwriting a file.

mod common;

use common::*;
use same_recordings::rotate::recording_files;
use same_recordings::*;
use same_schemas::MessageKind;

const T0: u64 = 1_700_000_000_000_000_000;

fn policy(dir: &std::path::Path, max_file_bytes: u64) -> RotationPolicy {
    RotationPolicy {
        dir: dir.to_path_buf(),
        prefix: "bed2".into(),
        max_file_bytes,
        idle_close_ns: u64::MAX,
    }
}

fn config() -> ConfigAttachment {
    ConfigAttachment {
        file_name: "same.toml".into(),
        media_type: "application/toml".into(),
        bytes: b"x = 1\n".to_vec(),
    }
}

#[test]
fn interleaved_sessions_each_get_their_own_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = RotatingWriter::new(
        policy(dir.path(), u64::MAX),
        metadata(),
        WriterOptions::default(),
        Some(config()),
    )
    .unwrap();
    let put = |w: &mut RotatingWriter, s: &str, kind: MessageKind, i: u64| {
        let payload = message(kind, s, i, T0 + i).encode().unwrap();
        w.write_received(&key(s, kind).to_string(), &payload, T0 + i)
            .unwrap()
    };
    put(&mut w, "s1", MessageKind::Complaint, 0);
    put(&mut w, "s2", MessageKind::Complaint, 1);
    put(&mut w, "s1", MessageKind::Target, 2);
    // Agent status has no session: it goes to a file of its own.
    let status = message(MessageKind::Status, "_", 3, T0).encode().unwrap();
    w.write_received("same/v1/_/_/_/status", &status, T0 + 3)
        .unwrap();
    assert!(
        w.current_path(&session("s1"))
            .unwrap()
            .ends_with("bed2-s1-0000.mcap")
    );
    assert_eq!(w.open_paths().len(), 3);
    put(&mut w, "s2", MessageKind::Target, 4);
    w.write(
        &key("s1", MessageKind::Command),
        &message(MessageKind::Command, "s1", 5, T0),
        T0 + 5,
    )
    .unwrap();
    let files = w.finish().unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        ["bed2-s1-0000.mcap", "bed2-s2-0000.mcap", "bed2-_-0000.mcap"]
    );

    let sessions: Vec<(Vec<String>, u64)> = files
        .iter()
        .map(|f| {
            let s = RecordingReader::open(f).unwrap().summary();
            (
                s.sessions.iter().map(|s| s.to_string()).collect(),
                s.messages,
            )
        })
        .collect();
    assert_eq!(
        sessions,
        [
            (vec!["s1".to_owned()], 3),
            (vec!["s2".to_owned()], 2),
            (vec!["_".to_owned()], 1)
        ]
    );
    for f in &files {
        let r = RecordingReader::open(f).unwrap();
        assert_eq!(r.metadata().unwrap(), metadata());
        assert_eq!(r.attachments().unwrap()[0].data, b"x = 1\n");
    }
    assert_eq!(recording_files(dir.path(), "bed2").unwrap().len(), 3);
}

#[test]
fn an_idle_session_is_finished_and_resumes_in_its_next_file() {
    let dir = tempfile::tempdir().unwrap();
    let mut p = policy(dir.path(), u64::MAX);
    p.idle_close_ns = 1_000;
    let mut w = RotatingWriter::new(p, metadata(), WriterOptions::default(), None).unwrap();
    let put = |w: &mut RotatingWriter, s: &str, i: u64, t: u64| {
        w.write(
            &key(s, MessageKind::Complaint),
            &message(MessageKind::Complaint, s, i, t),
            t,
        )
        .unwrap();
    };
    put(&mut w, "s1", 0, T0);
    put(&mut w, "s2", 1, T0 + 900);
    // s1 has been quiet for 1000 ns, s2 for 100 ns.
    let closed = w.close_idle(T0 + 1_000).unwrap();
    assert_eq!(closed.len(), 1);
    assert!(closed[0].ends_with("bed2-s1-0000.mcap"));
    // The finished file is complete: it reads with its summary while s2 is still open.
    assert_eq!(
        RecordingReader::open(&closed[0])
            .unwrap()
            .summary()
            .messages,
        1
    );
    assert!(w.current_path(&session("s1")).is_none());
    put(&mut w, "s1", 2, T0 + 5_000);
    assert!(
        w.current_path(&session("s1"))
            .unwrap()
            .ends_with("bed2-s1-0001.mcap")
    );
    assert!(w.close_session(&session("s2")).unwrap().is_some());
    assert_eq!(w.finish().unwrap().len(), 3);
}

#[test]
fn a_killed_recorder_leaves_every_flushed_chunk_of_every_session_readable() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = RotatingWriter::new(
        policy(dir.path(), u64::MAX),
        metadata(),
        WriterOptions::default(),
        None,
    )
    .unwrap();
    for i in 0..10 {
        let s = if i % 2 == 0 { "s1" } else { "s2" };
        w.write(
            &key(s, MessageKind::Anatomy),
            &message(MessageKind::Anatomy, s, i, T0 + i),
            T0 + i,
        )
        .unwrap();
    }
    w.flush().unwrap();
    let paths = w.open_paths();
    // A kill: the writer is never finished (no summary, no footer).
    std::mem::forget(w);
    for path in paths {
        let bytes = std::fs::read(&path).unwrap();
        let report = recover(&bytes, std::io::Cursor::new(Vec::new())).unwrap();
        assert_eq!(report.messages_kept, 5, "{path:?}");
    }
}

#[test]
fn rotates_past_the_size_limit_without_overwriting() {
    let dir = tempfile::tempdir().unwrap();
    // A file that is already there keeps its bytes.
    std::fs::write(dir.path().join("bed2-s1-0000.mcap"), b"older").unwrap();
    let options = WriterOptions {
        chunk_size_bytes: 1024,
        ..WriterOptions::default()
    };
    let mut w =
        RotatingWriter::new(policy(dir.path(), 8 * 1024), metadata(), options, None).unwrap();
    for i in 0..200 {
        w.write(
            &key("s1", MessageKind::Anatomy),
            &message(MessageKind::Anatomy, "s1", i, T0 + i),
            T0 + i,
        )
        .unwrap();
    }
    let files = w.finish().unwrap();
    assert!(files.len() >= 3, "{files:?}");
    assert!(files[0].ends_with("bed2-s1-0001.mcap"));
    assert_eq!(
        std::fs::read(dir.path().join("bed2-s1-0000.mcap")).unwrap(),
        b"older"
    );
    let schema_len = same_schemas::schema::json_schema_text(MessageKind::Anatomy).len() as u64;
    let mut total = 0;
    let mut last_log = None;
    for f in &files {
        let r = RecordingReader::open(f).unwrap();
        let s = r.summary();
        total += s.messages;
        // Files hold consecutive, non-overlapping stretches of the stream.
        let (start, end) = s.time_span_ns.unwrap();
        assert!(last_log.is_none_or(|l| l < start));
        last_log = Some(end);
        // Each file ends at the first chunk boundary past the limit: at most one chunk
        // (compressed) past it, plus the summary, which repeats the schema uncompressed.
        let len = std::fs::metadata(f).unwrap().len();
        assert!(
            len < 8 * 1024 + 1024 + schema_len + 4 * 1024,
            "{f:?}: {len} bytes"
        );
        if Some(f) != files.last() {
            assert!(len >= 8 * 1024, "{f:?} closed early: {len} bytes");
        }
    }
    assert_eq!(total, 200);
}

#[test]
fn refuses_bad_prefixes() {
    let dir = tempfile::tempdir().unwrap();
    let mut p = policy(dir.path(), 1);
    p.prefix = "../escape".into();
    assert!(matches!(
        RotatingWriter::new(p, metadata(), WriterOptions::default(), None),
        Err(WriteError::BadFileName(_))
    ));
}
