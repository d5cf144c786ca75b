//! Crash safety: a recording cut at seeded random offsets keeps exactly the messages of the
//! chunks completed before the cut, byte for byte.

mod common;

use std::io::Cursor;

use common::*;
use same_recordings::*;
use same_schemas::MessageKind;

const T0: u64 = 1_700_000_000_000_000_000;
const N: u64 = 300;

/// A recording of `N` messages of mixed kinds in small chunks.
fn recording() -> Vec<u8> {
    let options = WriterOptions {
        chunk_size_bytes: 2048,
        ..WriterOptions::default()
    };
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), &metadata(), options)
        .expect("test recording");
    w.attach_config("same.toml", "application/toml", b"mode = \"peer\"\n", T0)
        .expect("test recording");
    let kinds = [
        MessageKind::Complaint,
        MessageKind::Status,
        MessageKind::Command,
        MessageKind::Outcome,
    ];
    for i in 0..N {
        let kind = kinds[(i % 4) as usize];
        w.write(
            &key("s1", kind),
            &message(kind, "s1", i, T0 + i),
            T0 + 1_000 * i,
        )
        .expect("test recording");
        if i == N / 2 {
            w.write_undecoded("same/v1/site1/bed2/s1/target", b"{broken", T0 + 1_000 * i)
                .expect("test recording");
        }
    }
    w.finish().expect("test recording").into_inner()
}

/// A message as compared: channel id, sequence, log time, publish time, payload.
type Msg = (u16, u32, u64, u64, Vec<u8>);

/// Per chunk of the intact file: its end offset and its messages, from the summary's chunk
/// index (independent of the recovery code).
fn chunks(bytes: &[u8]) -> Vec<(u64, Vec<Msg>)> {
    let summary = mcap::Summary::read(bytes)
        .expect("test recording")
        .expect("test recording");
    summary
        .chunk_indexes
        .iter()
        .map(|index| {
            let messages = summary
                .stream_chunk(bytes, index)
                .expect("test recording")
                .map(|m| {
                    let m = m.expect("test recording");
                    (
                        m.channel.id,
                        m.sequence,
                        m.log_time,
                        m.publish_time,
                        m.data.into_owned(),
                    )
                })
                .collect();
            (index.chunk_start_offset + index.chunk_length, messages)
        })
        .collect()
}

#[test]
fn truncated_files_keep_every_complete_chunk() {
    let bytes = recording();
    let chunks = chunks(&bytes);
    assert!(chunks.len() > 10, "want many chunks, got {}", chunks.len());
    let data_end = chunks.last().unwrap().0 + 64;
    let mut rng = SplitMix(0x5A3E);
    let mut cuts: Vec<u64> = (0..12).map(|_| rng.range(200, data_end)).collect();
    // Exactly at a chunk end, one byte short of it, and just after the header record.
    let header_end = 17 + u64::from_le_bytes(bytes[9..17].try_into().unwrap());
    cuts.extend([chunks[3].0, chunks[3].0 - 1, header_end + 3]);
    // Inside the header record: nothing to recover.
    assert!(matches!(
        recover(&bytes[..20], Cursor::new(Vec::new())),
        Err(RecoverError::NoHeader)
    ));

    let mut kept_counts = std::collections::BTreeSet::new();
    for cut in cuts {
        let truncated = &bytes[..cut as usize];
        let mut out = Cursor::new(Vec::new());
        let report = recover(truncated, &mut out).unwrap();

        let expected: Vec<_> = chunks
            .iter()
            .filter(|(end, _)| *end <= cut)
            .flat_map(|(_, m)| m.clone())
            .collect();
        assert_eq!(report.messages_kept, expected.len() as u64, "cut at {cut}");
        kept_counts.insert(expected.len());
        assert_eq!(
            report.chunks_kept,
            chunks.iter().filter(|(end, _)| *end <= cut).count() as u64,
            "cut at {cut}"
        );
        assert_eq!(report.bytes_in, cut);
        assert!(report.bytes_dropped < cut, "cut at {cut}: {report:?}");
        assert!(!report.input_complete);

        let recovered = out.into_inner();
        let summary = mcap::Summary::read(&recovered)
            .unwrap()
            .expect("recovered file has a summary");
        let kept: Vec<_> = mcap::MessageStream::new(&recovered)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (
                    m.channel.id,
                    m.sequence,
                    m.log_time,
                    m.publish_time,
                    m.data.into_owned(),
                )
            })
            .collect();
        assert_eq!(kept, expected, "cut at {cut}: messages differ");
        assert_eq!(
            summary.stats.map(|s| s.message_count),
            Some(expected.len() as u64)
        );

        if cut > 1_000 {
            let reader = RecordingReader::from_bytes(recovered).unwrap();
            assert_eq!(reader.metadata().unwrap(), metadata(), "cut at {cut}");
            assert_eq!(reader.attachments().unwrap().len(), 1);
        }
    }
    // The cuts fall at many different places: none, some and most chunks kept.
    assert!(kept_counts.len() >= 8, "{kept_counts:?}");
    assert!(kept_counts.contains(&0));
}

#[test]
fn an_intact_file_recovers_whole() {
    let bytes = recording();
    let mut out = Cursor::new(Vec::new());
    let report = recover(&bytes, &mut out).unwrap();
    assert!(report.input_complete);
    assert_eq!(report.bytes_dropped, 0);
    assert_eq!(report.messages_kept, N + 1);
    // The recording's metadata records, and the chain's signing, checkpoint and final records.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(report.metadata_kept, summary.metadata_indexes.len() as u64);
    assert!(report.metadata_kept > 3);
    assert_eq!(report.chain_checked_records, report.chain_records);
    assert_eq!(report.attachments_kept, 1);
    let original = RecordingReader::from_bytes(bytes)
        .unwrap()
        .messages()
        .unwrap();
    let recovered = RecordingReader::from_bytes(out.into_inner())
        .unwrap()
        .messages()
        .unwrap();
    assert_eq!(original, recovered);
}

#[test]
fn recovers_files_on_disk_and_refuses_non_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = recording();
    let input = dir.path().join("cut.mcap");
    std::fs::write(&input, &bytes[..bytes.len() / 3]).unwrap();
    let output = dir.path().join("fixed.mcap");
    let report = recover_file(&input, &output).unwrap();
    assert!(report.messages_kept > 0);
    let reader = RecordingReader::open(&output).unwrap();
    assert_eq!(reader.summary().messages, report.messages_kept);

    assert!(matches!(
        recover(b"PK\x03\x04 not mcap", Cursor::new(Vec::new())),
        Err(RecoverError::NotMcap)
    ));
    assert!(matches!(
        recover_file(&dir.path().join("none"), &output),
        Err(RecoverError::Read { .. })
    ));
}

#[test]
fn a_flushed_file_on_disk_recovers_while_still_open() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let mut w = RecordingWriter::create(&path, &metadata(), WriterOptions::default()).unwrap();
    for i in 0..20 {
        w.write(
            &key("s1", MessageKind::Status),
            &message(MessageKind::Status, "s1", i, T0),
            T0 + i,
        )
        .unwrap();
    }
    w.flush().unwrap();
    // The writer is still open: the file on disk is what a crash now would leave.
    let on_disk = std::fs::read(&path).unwrap();
    assert!(!matches!(mcap::Summary::read(&on_disk), Ok(Some(_))));
    assert!(RecordingReader::from_bytes(on_disk.clone()).is_err());
    let mut out = Cursor::new(Vec::new());
    let report = recover(&on_disk, &mut out).unwrap();
    assert_eq!(report.messages_kept, 20);
    assert_eq!(report.bytes_dropped, 0, "a flush leaves only whole records");
    let messages = RecordingReader::from_bytes(out.into_inner())
        .unwrap()
        .messages()
        .unwrap();
    assert_eq!(messages.len(), 20);
    w.finish().unwrap();
}
