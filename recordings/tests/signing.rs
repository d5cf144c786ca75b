//! Tamper evidence: signed recordings verify; a byte flipped anywhere, a consistent edit with
//! the CRCs recomputed, a file removed from a session and a cut file are each caught, and say
//! where; `recover` keeps the signed prefix verifiable and never writes over its input.

mod common;

use std::io::Cursor;
use std::path::{Path, PathBuf};

use common::*;
use same_recordings::hashchain::{ChainLink, PrevHead};
use same_recordings::integrity::{
    self, Corruption, SignatureState, Trust, Verdict, check_file, verify,
};
use same_recordings::session_chain::LinkState;
use same_recordings::*;
use same_schemas::{AnyMessage, MessageKind};

const T0: u64 = 1_700_000_000_000_000_000;

fn key() -> RecorderKey {
    RecorderKey::from_seed([7; 32])
}

/// A signed recording of one session's pipeline messages in small chunks, with a config
/// attachment.
fn signed_recording(signing_key: Option<RecorderKey>) -> Vec<u8> {
    let options = WriterOptions {
        chunk_size_bytes: 4096,
        ..WriterOptions::default()
    };
    let signing = Signing {
        key: signing_key,
        link: ChainLink::default(),
    };
    let mut w =
        RecordingWriter::with_signing(Cursor::new(Vec::new()), &metadata(), options, signing)
            .expect("writer");
    w.attach_config("same.toml", "application/toml", b"mode = \"peer\"\n", T0)
        .expect("attach");
    let kinds = [
        MessageKind::Complaint,
        MessageKind::Target,
        MessageKind::Anatomy,
        MessageKind::ProbeInit,
        MessageKind::Outcome,
        MessageKind::Status,
    ];
    for i in 0..24u64 {
        let kind = kinds[(i % kinds.len() as u64) as usize];
        w.write(
            &common::key("s1", kind),
            &message(kind, "s1", i, T0 + i),
            T0 + 10 * i,
        )
        .expect("write");
        if i == 11 {
            w.flush().expect("flush");
        }
    }
    w.finish().expect("finish").into_inner()
}

fn verdict_of(bytes: &[u8], trusted: &[PublicKey]) -> Verdict {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("f.mcap");
    std::fs::write(&path, bytes).expect("write");
    check_file(&path, trusted).expect("check").verdict()
}

#[test]
fn a_signed_recording_verifies_and_names_its_key() {
    let bytes = signed_recording(Some(key()));
    let v = verify(&bytes).expect("not corrupt");
    let SignatureState::Signed {
        key: signer,
        records,
        checkpoints,
    } = &v.signature
    else {
        panic!("{:?}", v.signature);
    };
    assert_eq!(*signer, key().public());
    // same.signing + the metadata records + attachment + schemas + channels + 24 messages.
    assert!(*records > 24 + 3, "{records}");
    assert!(*checkpoints >= 3, "{checkpoints}");
    assert_eq!(v.signature.trust(&[key().public()]), Trust::Trusted);
    let other = RecorderKey::from_seed([8; 32]).public();
    assert!(matches!(v.signature.trust(&[other]), Trust::Untrusted(_)));
    assert_eq!(verdict_of(&bytes, &[key().public()]), Verdict::Pass);
    assert_eq!(verdict_of(&bytes, &[other]), Verdict::Untrusted);
    assert_eq!(verdict_of(&bytes, &[]), Verdict::Pass);
    // Still an ordinary recording.
    let reader = RecordingReader::from_bytes(bytes).expect("reader");
    assert_eq!(reader.metadata().expect("metadata"), metadata());
    assert_eq!(reader.messages().expect("messages").len(), 24);
}

#[test]
fn an_unsigned_recording_says_so() {
    let bytes = signed_recording(None);
    let v = verify(&bytes).expect("not corrupt");
    assert!(
        matches!(&v.signature, SignatureState::Unsigned { reason, .. } if reason.contains("no signing key")),
        "{:?}",
        v.signature
    );
    assert_eq!(verdict_of(&bytes, &[]), Verdict::Pass);
    assert_eq!(verdict_of(&bytes, &[key().public()]), Verdict::Untrusted);
}

#[test]
fn a_byte_flipped_at_every_997th_offset_never_passes() {
    let bytes = signed_recording(Some(key()));
    let trusted = [key().public()];
    let mut flips = 0;
    for offset in (0..bytes.len()).step_by(997) {
        for mask in [0x01u8, 0x80] {
            let mut bad = bytes.clone();
            bad[offset] ^= mask;
            let verdict = match verify(&bad) {
                Err(_) => Verdict::Corrupt,
                Ok(v) if v.signature.is_invalid() => Verdict::SignatureInvalid,
                Ok(v) => match v.signature.trust(&trusted) {
                    Trust::Trusted => Verdict::Pass,
                    _ => Verdict::Untrusted,
                },
            };
            assert_ne!(
                verdict,
                Verdict::Pass,
                "flip {mask:#04x} at offset {offset} of {} passed",
                bytes.len()
            );
            flips += 1;
        }
    }
    assert!(flips >= 20, "{flips} flips over {} bytes", bytes.len());
    // The last bytes too: the footer's CRC and the end magic.
    for offset in bytes.len() - 16..bytes.len() {
        let mut bad = bytes.clone();
        bad[offset] ^= 0x10;
        assert!(verify(&bad).is_err(), "flip at {offset} in the footer");
    }
}

#[test]
fn a_flipped_bit_inside_a_chunk_is_corrupt_at_that_chunk() {
    let bytes = signed_recording(Some(key()));
    let summary = mcap::Summary::read(&bytes).expect("read").expect("summary");
    let index = &summary.chunk_indexes[1];
    let offset = (index.chunk_start_offset + index.chunk_length / 2) as usize;
    let mut bad = bytes.clone();
    bad[offset] ^= 0x04;
    let err = verify(&bad).expect_err("corrupt");
    assert!(
        matches!(err, Corruption::Chunk { chunk: 1, offset, .. } if offset == index.chunk_start_offset),
        "{err}"
    );
    assert!(
        err.to_string().starts_with("corrupt at chunk 1 (offset "),
        "{err}"
    );
}

#[test]
fn a_cut_file_points_to_recover() {
    let bytes = signed_recording(Some(key()));
    let err = verify(&bytes[..bytes.len() / 2]).expect_err("cut");
    assert!(err.is_truncation(), "{err}");
    assert!(err.to_string().contains("same recover"), "{err}");
    assert_eq!(verify(b"not an mcap file"), Err(Corruption::NotMcap));
}

/// Rewrites a recording record by record with `edit` applied to every message payload, as an
/// editor with the MCAP library would: CRCs, indexes and summary all recomputed.
fn rewrite(bytes: &[u8], edit: impl Fn(&[u8]) -> Vec<u8>) -> Vec<u8> {
    use mcap::records::Record;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(Cursor::new(Vec::new()))
        .expect("writer");
    let mut copy = |r: Record<'_>| match r {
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
            w.write_to_known_channel(&header, &edit(&data))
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
    };
    for r in mcap::read::ChunkFlattener::new(bytes).expect("flatten") {
        copy(r.expect("record"));
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

#[test]
fn a_consistent_edit_with_crcs_recomputed_fails_the_signature() {
    let bytes = signed_recording(Some(key()));
    // Unchanged, the rewrite still verifies: the chain is over content, not chunking.
    let same = rewrite(&bytes, <[u8]>::to_vec);
    assert_eq!(verdict_of(&same, &[key().public()]), Verdict::Pass);

    // The complaint's text and every output's copy of it, changed together.
    let original = match message(MessageKind::Complaint, "s1", 0, T0) {
        AnyMessage::Complaint(c) => c.text.clone(),
        _ => unreachable!(),
    };
    assert!(original.len() > 6);
    let edited = rewrite(&bytes, |data| {
        String::from_utf8_lossy(data)
            .replace(&original, "no pain at all, discharge the patient")
            .into_bytes()
    });
    assert_ne!(edited, bytes);
    let v = verify(&edited).expect("the CRCs are consistent");
    let SignatureState::Invalid { reason, first_bad } = &v.signature else {
        panic!("an edit passed: {:?}", v.signature);
    };
    let first_bad = first_bad.expect("where the chain breaks");
    assert!(reason.contains("head"), "{reason}");
    assert!(first_bad.record >= 1, "{first_bad}");
    assert_eq!(verdict_of(&edited, &[]), Verdict::SignatureInvalid);
    assert_eq!(
        verdict_of(&edited, &[key().public()]),
        Verdict::SignatureInvalid
    );

    // Re-signing with another key is caught by the trust list.
    let forged = {
        let dir = tempfile::tempdir().expect("tempdir");
        let reader = RecordingReader::from_bytes(edited).expect("reader");
        let mut w = RotatingWriter::new(
            policy(dir.path(), u64::MAX),
            metadata(),
            WriterOptions::default(),
            None,
        )
        .expect("writer")
        .with_signing_key(Some(RecorderKey::from_seed([9; 32])));
        for m in reader.messages().expect("messages") {
            w.write_received(&m.topic, &m.payload, m.log_time_ns)
                .expect("write");
        }
        let files = w.finish().expect("finish");
        std::fs::read(&files[0]).expect("read")
    };
    assert_eq!(verdict_of(&forged, &[]), Verdict::Pass);
    assert_eq!(verdict_of(&forged, &[key().public()]), Verdict::Untrusted);
}

fn policy(dir: &Path, max_file_bytes: u64) -> RotationPolicy {
    RotationPolicy {
        dir: dir.to_path_buf(),
        prefix: "rec".into(),
        max_file_bytes,
        idle_close_ns: u64::MAX,
    }
}

/// Four files of one session, rotated by size.
fn rotated(dir: &Path) -> Vec<PathBuf> {
    let mut w = RotatingWriter::new(
        policy(dir, 6 * 1024),
        metadata(),
        WriterOptions {
            chunk_size_bytes: 2048,
            ..WriterOptions::default()
        },
        None,
    )
    .expect("writer")
    .with_signing_key(Some(key()));
    let mut i = 0;
    while w
        .current_path(&session("s1"))
        .is_none_or(|p| !p.ends_with("rec-s1-0003.mcap"))
    {
        let kind = [MessageKind::Outcome, MessageKind::Complaint][(i % 2) as usize];
        w.write(
            &common::key("s1", kind),
            &message(kind, "s1", i, T0 + i),
            T0 + i,
        )
        .expect("write");
        i += 1;
        assert!(i < 2_000, "never rotated to a fourth file");
    }
    let files = w.finish().expect("finish");
    assert_eq!(files.len(), 4, "{files:?}");
    files
}

#[test]
fn rotated_files_chain_and_a_removed_one_is_detected() {
    let dir = tempfile::tempdir().expect("tempdir");
    let files = rotated(dir.path());
    for (i, f) in files.iter().enumerate() {
        let check = check_file(f, &[key().public()]).expect("check");
        assert_eq!(check.verdict(), Verdict::Pass, "{:?}", check.lines());
        assert_eq!(
            check.links,
            Some(LinkState::Complete {
                files: i as u32 + 1
            })
        );
        let v = check.outcome.as_ref().expect("verified");
        let link = v.link.as_ref().expect("link");
        assert_eq!(link.file_index, i as u32);
        assert_eq!(link.prev == PrevHead::None, i == 0);
    }
    // Each file names the final head of the one before.
    let heads: Vec<_> = files
        .iter()
        .map(|f| integrity::verify_file(f).expect("verify"))
        .collect();
    for pair in heads.windows(2) {
        assert_eq!(
            pair[1].link.as_ref().map(|l| l.prev),
            pair[0].final_head.map(PrevHead::Known)
        );
    }

    // Remove the second file: the third and fourth no longer chain back.
    std::fs::remove_file(&files[1]).expect("remove");
    let check = check_file(&files[2], &[key().public()]).expect("check");
    assert_eq!(check.verdict(), Verdict::SignatureInvalid);
    assert!(
        matches!(&check.links, Some(LinkState::Broken { reason }) if reason.contains("rec-s1-0001")),
        "{:?}",
        check.links
    );
    assert_eq!(
        check_file(&files[3], &[]).expect("check").verdict(),
        Verdict::SignatureInvalid
    );
    // Put the fourth in the second's place (reordered): caught by its index and head.
    std::fs::copy(&files[3], &files[1]).expect("copy");
    let check = check_file(&files[2], &[]).expect("check");
    assert_eq!(
        check.verdict(),
        Verdict::SignatureInvalid,
        "{:?}",
        check.lines()
    );
}

#[test]
fn recover_keeps_the_signed_prefix_and_marks_the_tail_unsigned() {
    let bytes = signed_recording(Some(key()));
    // Cut inside the last chunk: everything before it is complete.
    let summary = mcap::Summary::read(&bytes).expect("read").expect("summary");
    let last = summary.chunk_indexes.last().expect("chunks");
    let cut = (last.chunk_start_offset + last.chunk_length / 2) as usize;
    let mut out = Cursor::new(Vec::new());
    let report = recover(&bytes[..cut], &mut out).expect("recover");
    assert!(report.chain_checked_records > 0, "{report:?}");
    assert!(report.chain_records >= report.chain_checked_records);
    let recovered = out.into_inner();
    let v = verify(&recovered).expect("a valid file");
    let SignatureState::SignedPrefix {
        key: signer,
        signed_records,
        records,
        ..
    } = &v.signature
    else {
        panic!("{:?}", v.signature);
    };
    assert_eq!(*signer, key().public());
    assert_eq!(*signed_records, report.chain_checked_records);
    assert_eq!(*records, report.chain_records);
    assert!(v.signature.describe().contains("UNSIGNED"));
    assert_eq!(verdict_of(&recovered, &[]), Verdict::Pass);
    assert_eq!(
        verdict_of(&recovered, &[key().public()]),
        Verdict::Untrusted
    );

    // An edit inside the signed prefix of the recovered file is still caught.
    let complaint = match message(MessageKind::Complaint, "s1", 0, T0) {
        AnyMessage::Complaint(c) => c.text.clone(),
        _ => unreachable!(),
    };
    let edited = rewrite(&recovered, |d| {
        String::from_utf8_lossy(d)
            .replace(&complaint, "edited")
            .into_bytes()
    });
    assert_eq!(verdict_of(&edited, &[]), Verdict::SignatureInvalid);
}

#[test]
fn recover_never_writes_over_its_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Not MCAP, recovered "in place": refused, the input untouched.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"this is not a recording at all").expect("write");
    assert!(matches!(
        recover_file(&junk, &junk),
        Err(RecoverError::SameFile(_))
    ));
    assert_eq!(
        std::fs::read(&junk).expect("read"),
        b"this is not a recording at all"
    );
    let out = dir.path().join("out.mcap");
    assert!(matches!(
        recover_file(&junk, &out),
        Err(RecoverError::NotMcap)
    ));
    assert!(!out.exists(), "no output for a refused input");

    // A cut recording recovered onto itself: refused, untouched.
    let bytes = signed_recording(Some(key()));
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    assert!(matches!(
        recover_file(&cut, &cut),
        Err(RecoverError::SameFile(_))
    ));
    assert_eq!(
        std::fs::read(&cut).expect("read"),
        &bytes[..bytes.len() / 2]
    );

    // Just the magic: nothing to recover.
    let magic = dir.path().join("magic.mcap");
    std::fs::write(&magic, mcap::MAGIC).expect("write");
    assert_eq!(mcap::MAGIC.len(), 8);
    assert!(matches!(
        recover_file(&magic, &out),
        Err(RecoverError::NoHeader)
    ));
    assert!(!out.exists());

    // A good recovery lands whole at the output, with no temporary file left.
    let report = recover_file(&cut, &out).expect("recover");
    assert!(report.messages_kept > 0);
    assert!(verify(&std::fs::read(&out).expect("read")).is_ok());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
