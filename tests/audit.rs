//! `same audit` on a real demo session: the recording of the whole chain (triage, cloud CSG,
//! edge body fit, ARI and ATI, scripted robot) re-runs bit for bit; a flipped byte, a changed
//! number or a swapped asset hash fails and names the message; a different thread count still
//! matches and the report says why.

mod demo_session;

use std::path::Path;
use std::process::Command;

use same_recordings::{RecordedMessage, RecordingReader, RecordingWriter, WriterOptions};
use same_schemas::{AnyMessage, AssetKind, MessageKind};
use serde_json::Value;

/// Runs `same audit FILE --method lexical --json` with extra environment; returns the exit
/// status's success and the report.
fn audit(file: &Path, env: &[(&str, &str)]) -> (bool, Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_same"))
        .args(["audit", "--method", "lexical", "--json"])
        .arg(file)
        .envs(env.iter().copied())
        .output()
        .expect("run same audit");
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "audit JSON ({e}): {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.success(), report)
}

/// A copy of `src` with some payloads replaced (`edit` returns the new bytes).
fn rewrite(src: &Path, dst: &Path, mut edit: impl FnMut(&RecordedMessage) -> Option<Vec<u8>>) {
    let reader = RecordingReader::open(src).expect("recording");
    let mut w = RecordingWriter::create(
        dst,
        &reader.metadata().expect("metadata"),
        WriterOptions::default(),
    )
    .expect("writer");
    for m in reader.messages().expect("messages") {
        if m.key.is_none() {
            continue; // scenes: not audited
        }
        let payload = edit(&m).unwrap_or_else(|| m.payload.clone());
        w.write_received(&m.topic, &payload, m.log_time_ns)
            .expect("write");
    }
    w.finish().expect("finish");
}

fn mismatches(report: &Value) -> Vec<&Value> {
    report["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .filter(|c| c["verdict"] != "match")
        .collect()
}

fn first_of(file: &Path, kind: MessageKind) -> RecordedMessage {
    RecordingReader::open(file)
        .expect("recording")
        .messages()
        .expect("messages")
        .into_iter()
        .find(|m| m.kind() == Some(kind))
        .expect("a message of the kind")
}

#[test]
fn a_demo_session_audits_bit_for_bit_and_tampering_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = demo_session::recording(dir.path());

    // The recording as made: every output reproduces, bit for bit.
    let (ok, report) = audit(&file, &[]);
    assert!(ok, "{report:#}");
    let checked = report["checked"].as_u64().expect("checked");
    assert_eq!(report["matches"].as_u64(), Some(checked));
    assert_eq!(
        report["tolerance"]["mode"], "exact",
        "same build, same platform"
    );
    let kinds: Vec<&str> = report["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .filter_map(|c| c["kind"].as_str())
        .collect();
    for kind in ["target", "body", "anatomy", "probe_init"] {
        assert!(kinds.contains(&kind), "{kind} audited: {kinds:?}");
    }
    for a in report["assets"].as_array().expect("assets") {
        assert_eq!(a["available_sha256"], a["recorded_sha256"], "{a}");
    }
    let asset_kinds: Vec<&str> = report["assets"]
        .as_array()
        .expect("assets")
        .iter()
        .filter_map(|a| a["kind"].as_str())
        .collect();
    assert_eq!(asset_kinds, ["semantic_db", "body_model", "prior"]);

    // One thread, or three: the same outputs bit for bit, and the report says why.
    for threads in ["1", "3"] {
        let (ok, r) = audit(&file, &[("RAYON_NUM_THREADS", threads)]);
        assert!(ok, "{r:#}");
        assert_eq!(r["matches"].as_u64(), Some(checked));
        assert_eq!(r["threads"]["rayon_num_threads"], threads);
        assert!(
            r["threads"]["note"]
                .as_str()
                .is_some_and(|n| n.contains("one thread")),
            "{r:#}"
        );
    }

    // One byte of a probe initialization: a digit of its first target's `p_tar[0]`.
    let probe = first_of(&file, MessageKind::ProbeInit);
    let probe_id = probe
        .decode()
        .expect("probe")
        .envelope()
        .message_id
        .to_string();
    let flipped = dir.path().join("flipped-byte.mcap");
    rewrite(&file, &flipped, |m| {
        (m.topic == probe.topic && m.payload == probe.payload).then(|| {
            let mut p = m.payload.clone();
            let start = find(&p, b"\"p_tar\":[") + b"\"p_tar\":[".len();
            let len = p[start..]
                .iter()
                .position(|b| !(b.is_ascii_digit() || b"-.eE+".contains(b)))
                .expect("a number");
            // The third digit after the decimal point: a change far above the last digit,
            // which at 17 significant digits may not change the `f64`.
            let point = (start..start + len)
                .find(|&i| p[i] == b'.')
                .expect("a decimal point");
            let digit = point + 3;
            assert!(p[digit].is_ascii_digit(), "a digit");
            p[digit] = if p[digit] == b'9' { b'8' } else { p[digit] + 1 };
            p
        })
    });
    let (ok, r) = audit(&flipped, &[]);
    assert!(!ok, "a flipped byte fails the audit: {r:#}");
    let bad = mismatches(&r);
    assert_eq!(bad.len(), 1, "{r:#}");
    assert_eq!(bad[0]["message_id"], probe_id.as_str());
    assert_eq!(bad[0]["kind"], "probe_init");
    assert_eq!(bad[0]["path"], "$.targets[0].p_tar[0]", "{:#}", bad[0]);

    // One number of an anatomy state, by one unit in the last place.
    let anatomy = first_of(&file, MessageKind::Anatomy);
    let AnyMessage::Anatomy(mut changed) = anatomy.decode().expect("anatomy") else {
        unreachable!()
    };
    let x = changed.organs[0].centroid[0];
    changed.organs[0].centroid[0] = f64::from_bits(x.to_bits() + 1);
    let anatomy_id = changed.envelope.message_id.to_string();
    let bytes = AnyMessage::Anatomy(changed).encode().expect("encode");
    let nudged = dir.path().join("one-ulp.mcap");
    rewrite(&file, &nudged, |m| {
        (m.topic == anatomy.topic && m.payload == anatomy.payload).then(|| bytes.clone())
    });
    let (ok, r) = audit(&nudged, &[]);
    assert!(!ok, "one ULP fails a bit-for-bit audit");
    let bad = mismatches(&r);
    assert_eq!(bad.len(), 1, "{r:#}");
    assert_eq!(bad[0]["message_id"], anatomy_id.as_str());
    assert_eq!(bad[0]["path"], "$.organs[0].centroid[0]");
    // Under the documented cross-platform tolerance, one ULP is within bounds.
    let out = Command::new(env!("CARGO_BIN_EXE_same"))
        .args(["audit", "--method", "lexical", "--tolerance", "float"])
        .arg(&nudged)
        .output()
        .expect("run same audit");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("comparison: float (abs 1e-6, rel 1e-6)"),
        "{text}"
    );

    // A swapped asset hash: the recorded prior is not this build's.
    let swapped = dir.path().join("swapped-asset.mcap");
    let other = "ab".repeat(32);
    rewrite(&file, &swapped, |m| {
        let mut message = m.decode().ok()?;
        let assets = &mut message.envelope_mut().assets;
        let prior = assets.iter_mut().find(|a| a.kind == AssetKind::Prior)?;
        prior.sha256 = other.clone();
        message.encode().ok()
    });
    let out = Command::new(env!("CARGO_BIN_EXE_same"))
        .args(["audit", "--method", "lexical"])
        .arg(&swapped)
        .output()
        .expect("run same audit");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "{text}");
    assert!(
        text.contains("asset Prior") && text.contains("NOT AVAILABLE"),
        "{text}"
    );
    assert!(
        text.contains("NOT REPRODUCIBLE")
            && text.contains(&other)
            && text.contains("the re-run with the assets available now gives the same content"),
        "the audit says exactly why the outputs still match: {text}"
    );
}

fn find(haystack: &[u8], needle: &[u8]) -> usize {
    haystack
        .windows(needle.len())
        .position(|w| w == needle)
        .expect("needle in the payload")
}
