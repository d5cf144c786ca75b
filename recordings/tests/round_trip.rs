//! Writing every message kind, undecoded payloads, metadata and attachments, and reading them
//! back from a real MCAP file.

mod common;

use std::io::Cursor;

use common::*;
use same_recordings::*;
use same_schemas::digest::sha256_hex;
use same_schemas::{MessageKind, SCHEMA_VERSION};

const T0: u64 = 1_700_000_000_000_000_000;

/// Writes one message of every kind (log times in reverse order), three undecoded payloads,
/// the config and one asset twice.
fn write_all(path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let mut w = RecordingWriter::create(
        path,
        &metadata(),
        WriterOptions {
            chunk_size_bytes: 4096,
            ..WriterOptions::default()
        },
    )?;
    w.attach_config(
        "same.toml",
        "application/toml",
        b"[recorder]\nmax_file_bytes = 1048576\n",
        T0,
    )?;
    let sha = w.attach_asset("prior.json", "application/json", b"{\"prior\":1}", T0)?;
    assert_eq!(
        w.attach_asset("prior-copy.json", "application/json", b"{\"prior\":1}", T0)?,
        sha
    );
    let n = MessageKind::ALL.len() as u64;
    for (i, kind) in MessageKind::ALL.into_iter().enumerate() {
        let i = i as u64;
        let m = message(kind, "s1", i, T0 + 10 * i);
        // Log times run backwards so that log-time order differs from file order.
        w.write(&key("s1", kind), &m, T0 + 1_000 * (n - i))?;
    }
    let good = message(MessageKind::Command, "s2", 100, T0).encode()?;
    assert_eq!(
        w.write_received(
            &key("s2", MessageKind::Command).to_string(),
            &good,
            T0 + 50_000
        )?
        .kind(),
        Some(MessageKind::Command)
    );
    let cases: [(&str, &[u8]); 3] = [
        ("same/v1/site1/bed2/s2/target", b"{not json"),
        (
            "same/v1/site1/bed2/s2/status",
            b"{\"schema_version\":1,\"envelope\":{\"publish_time_ns\":42}}",
        ),
        ("robot/raw/topic", b"\x00\x01binary"),
    ];
    for (k, payload) in cases {
        assert!(matches!(
            w.write_received(k, payload, T0 + 60_000)?,
            Received::Undecoded(_)
        ));
    }
    assert_eq!(
        w.stats(),
        WriteStats {
            messages: n + 1,
            undecoded: 3,
            other: 0,
            attachments: 2
        }
    );
    w.finish()?;
    Ok(())
}

#[test]
fn every_kind_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    write_all(&path).unwrap();
    let reader = RecordingReader::open(&path).unwrap();
    let messages = reader.messages().unwrap();
    assert_eq!(messages.len(), MessageKind::ALL.len() + 4);
    assert!(
        messages
            .windows(2)
            .all(|w| w[0].log_time_ns <= w[1].log_time_ns)
    );

    let n = MessageKind::ALL.len() as u64;
    for (i, kind) in MessageKind::ALL.into_iter().enumerate() {
        let i = i as u64;
        let m = messages
            .iter()
            .find(|m| {
                m.channel == ChannelKind::Message(kind)
                    && m.key.as_ref().is_some_and(|k| k.session.as_str() == "s1")
            })
            .unwrap();
        assert_eq!(m.topic, key("s1", kind).to_string());
        assert_eq!(m.key, Some(key("s1", kind)));
        assert_eq!(m.kind(), Some(kind));
        assert_eq!(m.publish_time_ns, T0 + 10 * i);
        assert_eq!(m.log_time_ns, T0 + 1_000 * (n - i));
        assert_eq!(m.decode().unwrap(), message(kind, "s1", i, T0 + 10 * i));
    }
    // The received payload is kept byte for byte.
    let good = message(MessageKind::Command, "s2", 100, T0)
        .encode()
        .unwrap();
    let received = messages
        .iter()
        .find(|m| m.log_time_ns == T0 + 50_000)
        .unwrap();
    assert_eq!(received.payload, good);

    let undecoded: Vec<_> = messages
        .iter()
        .filter(|m| m.channel == ChannelKind::Undecoded)
        .collect();
    assert_eq!(undecoded.len(), 3);
    assert_eq!(undecoded[0].payload, b"{not json");
    assert_eq!(undecoded[0].kind(), Some(MessageKind::Target));
    assert!(undecoded[0].decode().is_err());
    assert_eq!(
        undecoded[1].publish_time_ns, 42,
        "publish time peeked from the envelope"
    );
    assert_eq!(undecoded[2].key, None);
    assert_eq!(undecoded[2].publish_time_ns, T0 + 60_000);
    assert!(undecoded[2].decode().is_err());
}

#[test]
fn summary_metadata_and_attachments() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    write_all(&path).unwrap();
    let reader = RecordingReader::open(&path).unwrap();

    let summary = reader.summary();
    assert_eq!(summary.messages, MessageKind::ALL.len() as u64 + 4);
    assert_eq!(summary.channels.len(), MessageKind::ALL.len() + 4);
    assert_eq!(
        summary
            .sessions
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>(),
        ["s1", "s2"]
    );
    assert_eq!(summary.time_span_ns, Some((T0 + 1_000, T0 + 60_000)));
    assert_eq!(summary.attachments, 2);
    // same.recording, same.asset, same.config; the chain's same.signing, its checkpoints and
    // the final same.signature.
    assert!(
        summary.metadata_records >= 5,
        "{}",
        summary.metadata_records
    );
    assert!(summary.chunks >= 2, "4 KiB chunks: {}", summary.chunks);
    let per_topic = summary.messages_per_topic();
    assert_eq!(per_topic["same/v1/site1/bed2/s1/anatomy"], 1);
    for c in &summary.channels {
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.messages, 1);
        match &c.channel {
            ChannelKind::Message(kind) => assert_eq!(c.schema, kind.schema_name()),
            ChannelKind::Undecoded => assert_eq!(c.schema, ""),
            ChannelKind::Other(name) => panic!("unexpected channel {name}"),
        }
    }

    assert_eq!(reader.metadata().unwrap(), metadata());

    let attachments = reader.attachments().unwrap();
    assert_eq!(attachments.len(), 2, "the duplicate asset is stored once");
    assert_eq!(
        attachments[0].role,
        AttachmentRole::Config {
            file_name: "same.toml".into()
        }
    );
    assert_eq!(attachments[0].media_type, "application/toml");
    assert_eq!(attachments[0].log_time_ns, T0);
    let sha = sha256_hex(b"{\"prior\":1}");
    assert_eq!(
        attachments[1].role,
        AttachmentRole::Asset {
            sha256: sha.clone(),
            file_name: "prior.json".into()
        }
    );
    assert_eq!(attachments[1].name, format!("assets/{sha}/prior.json"));
    assert_eq!(attachments[1].data, b"{\"prior\":1}");
}

#[test]
fn channels_carry_the_json_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    write_all(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    for channel in summary.channels.values() {
        let Some(schema) = &channel.schema else {
            assert_eq!(
                channel.metadata.get("same.undecoded").map(String::as_str),
                Some("true")
            );
            continue;
        };
        let kind = MessageKind::ALL
            .into_iter()
            .find(|k| k.schema_name() == schema.name)
            .unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(
            &*schema.data,
            same_schemas::schema::json_schema_text(kind).as_bytes()
        );
    }
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let mcap::records::Record::Header(header) = header else {
        panic!("no header first")
    };
    assert!(header.library.starts_with("same-recordings/"));
    assert_eq!(SCHEMA_VERSION, 1);
}

#[test]
fn identical_inputs_give_identical_bytes() {
    let write = || {
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            &metadata(),
            WriterOptions::default(),
        )
        .unwrap();
        for (i, kind) in MessageKind::ALL.into_iter().enumerate() {
            w.write(
                &key("s1", kind),
                &message(kind, "s1", i as u64, T0),
                T0 + i as u64,
            )
            .unwrap();
        }
        w.write_undecoded("same/v1/site1/bed2/s1/body", b"[]", T0 + 99)
            .unwrap();
        w.finish().unwrap().into_inner()
    };
    let (a, b) = (write(), write());
    assert!(!a.is_empty());
    assert_eq!(a, b);
}

#[test]
fn rejects_a_message_on_the_wrong_key_and_bad_metadata() {
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &metadata(),
        WriterOptions::default(),
    )
    .unwrap();
    let err = w
        .write(
            &key("s1", MessageKind::Body),
            &message(MessageKind::Anatomy, "s1", 0, T0),
            T0,
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            WriteError::KindMismatch {
                key_kind: MessageKind::Body,
                message: MessageKind::Anatomy,
                ..
            }
        ),
        "{err}"
    );
    assert!(matches!(
        w.attach_config("a/b.toml", "text/plain", b"", T0),
        Err(WriteError::BadFileName(_))
    ));

    let mut bad = metadata();
    bad.host.clear();
    let err =
        RecordingWriter::new(Cursor::new(Vec::new()), &bad, WriterOptions::default()).unwrap_err();
    assert!(
        matches!(err, WriteError::Metadata(MetadataError::Empty("host"))),
        "{err}"
    );
}

#[test]
fn refuses_a_file_without_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    write_all(&path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() / 2);
    assert!(matches!(
        RecordingReader::from_bytes(bytes),
        Err(ReadError::NoSummary | ReadError::Mcap(_))
    ));
    assert!(matches!(
        RecordingReader::open(dir.path().join("missing.mcap")),
        Err(ReadError::Open { .. })
    ));
}
