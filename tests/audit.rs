//! `same audit` on real recordings:
//! - the default path across processes (router, recorder, edge, cloud with the dense MiniLM
//!   grounding, robot and triage, each a `same` process) re-runs bit for bit;
//! - a demo session (the whole chain in one process, BM25 grounding) re-runs bit for bit; a
//!   flipped byte, a changed number or a swapped asset hash fails and names the message; a
//!   different thread count still matches and the report says why.

mod demo_session;
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use same_agents::demo;
use same_agents::runtime::Mode;
use same_agents::runtime::liveliness::Presence;
use same_schemas::AgentRole;
use support::{endpoint, free_port, open, spawn, spawn_piped};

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

/// The deployed chain, each agent a process of the real binary, recorded by `same record`
/// (stopped by SIGTERM, as systemd stops it) and audited by `same audit` with its default
/// method (the one the recorded assets name: dense).
#[test]
fn a_dense_grounded_recording_made_across_processes_audits_bit_for_bit() {
    if !support::dense_ready() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().expect("utf-8").to_owned();
    let ep = endpoint(free_port());
    let _router = spawn(&["--loopback", "--listen", &ep, "router"]);
    std::thread::sleep(Duration::from_millis(300));
    let client = |verb: &[&str]| {
        let mut a = vec!["--mode", "client", "--no-multicast", "--connect", &ep];
        a.extend_from_slice(verb);
        spawn_piped(&a)
    };
    // A session's file is finished after 15 s of quiet (longer than any gap inside the
    // chain on 2 busy cores), so the test can wait for it whole: on SIGTERM the recorder
    // finishes its files at once, without writing what it has received but not yet taken.
    let mut recorder = client(&["record", "--out", &out, "--idle-close-s", "15"]);
    let _edge = client(&["edge", "--site", "site-a", "--bed", "bed-1"]);
    let _cloud = client(&["cloud"]);
    let mut robot = client(&[
        "robot", "--site", "site-a", "--bed", "bed-1", "--count", "1", "--json",
    ]);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let route = same_schemas::Route {
        site: "site-a".parse().expect("id"),
        bed: "bed-1".parse().expect("id"),
        session: "s-audit".parse().expect("id"),
    };
    runtime.block_on(async {
        let bus = open(Mode::Client, std::slice::from_ref(&ep), &[]).await;
        for role in [
            AgentRole::Recorder,
            AgentRole::Cloud,
            AgentRole::Edge,
            AgentRole::Robot,
        ] {
            let presence = Presence::watch(bus.session(), role).await.expect("watch");
            assert!(
                support::eventually(Duration::from_secs(60), || presence.any()).await,
                "the {role:?} agent is up"
            );
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        let model = same_edge::body::BodyModel::committed().expect("body model");
        let observation =
            demo::synthetic_observation(&model, bus.envelope(route.clone(), [])).expect("obs");
        bus.publish(&observation).await.expect("publish");
    });
    let triage = support::run(&[
        "--mode",
        "client",
        "--no-multicast",
        "--connect",
        &ep,
        "triage",
        demo::COMPLAINTS[0],
        "--site",
        "site-a",
        "--bed",
        "bed-1",
        "--session",
        "s-audit",
        "--wait",
        "60s",
        "--json",
    ]);
    assert!(
        triage.status.success(),
        "same triage: {}",
        String::from_utf8_lossy(&triage.stdout)
    );
    let line = robot.lines().next().expect("a robot line").expect("read");
    let executed: Value = serde_json::from_str(&line).expect("a JSON line");
    assert_eq!(executed["executed"], true, "{executed}");
    // Wait for the session's file to be finished (it opens) with the whole chain in it, up
    // to the outcome, then stop the recorder.
    let whole = |f: &Path| {
        RecordingReader::open(f).is_ok_and(|r| {
            let kinds: Vec<_> = r
                .messages()
                .map(|m| m.iter().filter_map(|m| m.kind()).collect())
                .unwrap_or_default();
            [MessageKind::ProbeInit, MessageKind::Outcome]
                .iter()
                .all(|k| kinds.contains(k))
        })
    };
    let deadline = std::time::Instant::now() + Duration::from_secs(180);
    while !std::fs::read_dir(dir.path())
        .expect("recordings")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .any(|f| f.to_string_lossy().contains("s-audit") && whole(&f))
    {
        assert!(
            std::time::Instant::now() < deadline,
            "no finished recording of the session with its probe and outcome"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    let status = recorder.terminate(Duration::from_secs(30));
    assert!(status.success(), "the recorder stops cleanly on SIGTERM");
    let files: Vec<PathBuf> = recorder
        .lines()
        .map(|l| PathBuf::from(l.expect("recorder output")))
        .filter(|f| f.to_string_lossy().contains("s-audit"))
        .collect();
    // The chain's file.
    let file = files
        .iter()
        .find(|f| whole(f))
        .unwrap_or_else(|| panic!("the recorder lists the session's file: {files:?}"));

    let out = Command::new(env!("CARGO_BIN_EXE_same"))
        .args(["audit", "--json"])
        .arg(file)
        .output()
        .expect("run same audit");
    let report: Value = serde_json::from_slice(&out.stdout).expect("audit JSON");
    assert!(out.status.success(), "{report:#}");
    let checked = report["checked"].as_u64().expect("checked");
    assert_eq!(report["matches"].as_u64(), Some(checked), "{report:#}");
    let kinds: Vec<&str> = report["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .filter_map(|c| c["kind"].as_str())
        .collect();
    for kind in ["target", "body", "anatomy", "probe_init"] {
        assert!(kinds.contains(&kind), "{kind} audited: {kinds:?}");
    }
    let method = report["method"].as_str().expect("method");
    assert!(
        method.contains("dense") && method.contains("from the recorded MiniLM model asset"),
        "the audit re-grounds densely because the targets name MiniLM: {method}"
    );
    let assets = report["assets"].to_string();
    assert!(assets.contains("semantic_db"), "{assets}");
    for a in report["assets"].as_array().expect("assets") {
        assert_eq!(a["available_sha256"], a["recorded_sha256"], "{a}");
    }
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
