//! The recorder agent over real Zenoh writes real MCAP files that read back, one per session
//! even when sessions interleave; `same inspect` summarises a file and follows its chains,
//! `same recover` repairs a truncated copy, `same replay` republishes a demo recording over
//! loopback Zenoh, and `same export` turns it into a dataset of executed poses.

mod demo_session;
mod support;

use std::process::Command;
use std::time::Duration;

use same_agents::recorder::{self, RecorderConfig};
use same_agents::runtime::Mode;
use same_recordings::RecordingReader;
use same_schemas::{AgentId, AnyMessage, KeyFilter, MessageKey, MessageKind, Route, examples};
use support::{endpoint, free_port, open};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_recorder_records_every_kind_and_bad_payloads() {
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let rec_bus = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let tx = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let config = RecorderConfig {
        keyexpr: KeyFilter::all().to_string(),
        out_dir: dir.path().to_path_buf(),
        prefix: "test".into(),
        max_file_bytes: 64 * 1024 * 1024,
        idle_close: recorder::IDLE_CLOSE,
        scenes: true,
        agent: AgentId::new("rec-test").expect("id"),
        signing_key: None,
    };
    let support::InProcess {
        stop: stop_tx,
        task: recording,
    } = support::run_recorder(rec_bus, config);
    tokio::time::sleep(Duration::from_millis(500)).await;

    let route = examples::route();
    for message in examples::all(&route) {
        let key = MessageKey::for_route(&route, message.kind()).to_string();
        tx.put_raw(&key, message.encode().expect("encode"))
            .await
            .expect("put");
    }
    let bad_key = MessageKey::for_route(&route, MessageKind::Target).to_string();
    tx.put_raw(&bad_key, b"{\"broken\":".to_vec())
        .await
        .expect("put");
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop_tx.send(()).expect("stop");
    let report = recording.await.expect("join").expect("recorder");

    assert_eq!(report.messages, 11);
    assert_eq!(report.undecoded, 1);
    assert_eq!(report.files.len(), 1, "one session, one file");
    // The body, anatomy and probe initialization each add scene messages (skin; organs and
    // the body frame; probe targets).
    assert_eq!(report.scene_messages, 4);
    let reader = RecordingReader::open(&report.files[0]).expect("readable MCAP");
    let all = reader.messages().expect("messages");
    let messages: Vec<_> = all.iter().filter(|m| m.key.is_some()).collect();
    let decoded: Vec<AnyMessage> = messages.iter().filter_map(|m| m.decode().ok()).collect();
    assert_eq!(
        decoded,
        examples::all(&route),
        "every kind recorded exactly as sent, in order"
    );
    assert_eq!(messages.len(), 12, "the bad payload is on record too");
    assert_eq!(all.len(), 12 + 4);

    let inspect = Command::new(env!("CARGO_BIN_EXE_same"))
        .args(["inspect", "--json"])
        .arg(&report.files[0])
        .output()
        .expect("run same inspect");
    assert!(
        inspect.status.success(),
        "{}",
        String::from_utf8_lossy(&inspect.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&inspect.stdout).expect("json");
    assert_eq!(summary["messages"], 16);
    assert_eq!(summary["sessions"]["sess-0001"]["probe_init"], 1);

    // A crash mid-file: cut the file, recover it, and keep what the complete chunks held.
    let bytes = std::fs::read(&report.files[0]).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let fixed = dir.path().join("fixed.mcap");
    let recover = Command::new(env!("CARGO_BIN_EXE_same"))
        .args(["recover", "--json"])
        .arg(&cut)
        .arg("--out")
        .arg(&fixed)
        .output()
        .expect("run same recover");
    assert!(
        recover.status.success(),
        "{}",
        String::from_utf8_lossy(&recover.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&recover.stdout).expect("json");
    let kept = r["messages_kept"].as_u64().expect("count");
    let readable = RecordingReader::open(&fixed)
        .expect("recovered file is valid")
        .messages()
        .expect("messages");
    assert_eq!(readable.len() as u64, kept);
    // The one chunk holds all 16 messages: the cut either falls after it (all kept) or in it.
    assert!(kept == 16 || kept == 0, "kept {kept}");
    assert_eq!(r["bytes_in"].as_u64(), Some((bytes.len() * 2 / 3) as u64));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn interleaved_sessions_over_zenoh_each_get_their_own_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let rec_bus = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let tx = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let config = RecorderConfig {
        keyexpr: KeyFilter::all().to_string(),
        out_dir: dir.path().to_path_buf(),
        prefix: "bed".into(),
        max_file_bytes: 64 * 1024 * 1024,
        idle_close: recorder::IDLE_CLOSE,
        scenes: false,
        agent: AgentId::new("rec-interleaved").expect("id"),
        signing_key: None,
    };
    let support::InProcess {
        stop: stop_tx,
        task: recording,
    } = support::run_recorder(rec_bus, config);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let routes: Vec<Route> = ["sess-a", "sess-b", "sess-c"]
        .iter()
        .map(|s| Route {
            session: s.parse().expect("session"),
            ..examples::route()
        })
        .collect();
    // Round robin: a, b, c, a, b, c, ...
    let kinds = [
        MessageKind::Complaint,
        MessageKind::Target,
        MessageKind::Command,
    ];
    for kind in kinds {
        for route in &routes {
            let m = examples::example(kind, route);
            let key = MessageKey::for_route(route, kind).to_string();
            tx.put_raw(&key, m.encode().expect("encode"))
                .await
                .expect("put");
        }
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    stop_tx.send(()).expect("stop");
    let report = recording.await.expect("join").expect("recorder");
    assert_eq!(report.messages, 9);
    let names: Vec<String> = report
        .files
        .iter()
        .map(|f| f.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "bed-sess-a-0000.mcap",
            "bed-sess-b-0000.mcap",
            "bed-sess-c-0000.mcap"
        ]
    );
    for (file, route) in report.files.iter().zip(&routes) {
        let r = RecordingReader::open(file).expect("readable");
        let s = r.summary();
        assert_eq!(s.messages, 3, "{file:?}");
        assert_eq!(s.sessions.iter().collect::<Vec<_>>(), [&route.session]);
    }
}

#[test]
fn a_demo_recording_replays_exports_and_inspects() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = demo_session::recording(dir.path());
    let reader = RecordingReader::open(&file).expect("recording");
    let recorded = reader.messages().expect("messages");

    // Inspect follows each complaint to its target, probe and outcome.
    let inspect = Command::new(env!("CARGO_BIN_EXE_same"))
        .arg("inspect")
        .arg(&file)
        .output()
        .expect("run same inspect");
    let text = String::from_utf8_lossy(&inspect.stdout);
    assert!(inspect.status.success(), "{text}");
    let chains: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("complaint demo-"))
        .collect();
    assert_eq!(chains.len(), 2, "{text}");
    for line in &chains {
        for step in ["-> target ", "-> probe ", "-> outcome #"] {
            assert!(line.contains(step), "{line}");
        }
    }

    // Export: one row per executed pose, with hashes back to the recording.
    let outcomes: Vec<AnyMessage> = recorded
        .iter()
        .filter(|m| m.kind() == Some(MessageKind::Outcome))
        .map(|m| m.decode().expect("outcome"))
        .collect();
    assert!(!outcomes.is_empty());
    let out = dir.path().join("dataset");
    let export = Command::new(env!("CARGO_BIN_EXE_same"))
        .arg("export")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run same export");
    assert!(
        export.status.success(),
        "{}",
        String::from_utf8_lossy(&export.stderr)
    );
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(out.join("poses.jsonl"))
        .expect("dataset")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON row"))
        .collect();
    assert_eq!(rows.len(), outcomes.len());
    let file_sha = same_schemas::digest::sha256_file(&file).expect("read");
    for (row, outcome) in rows.iter().zip(&outcomes) {
        let AnyMessage::Outcome(o) = outcome else {
            unreachable!()
        };
        assert_eq!(row["recording"]["sha256"], file_sha.as_str());
        assert_eq!(row["outcome"]["message_id"], o.envelope.message_id.as_str());
        assert_eq!(
            row["outcome"]["digest"],
            same_schemas::codec::content_digest(o.as_ref()).as_str()
        );
        assert_eq!(row["y"], u8::from(o.verdict.organ_seen));
        assert_eq!(
            row["pose"]["pose"],
            serde_json::to_value(o.executed_pose.pose).expect("pose")
        );
        assert!(
            row["observation"]["keypoints_3d"]
                .as_array()
                .is_some_and(|k| !k.is_empty())
        );
        let organs = row["anatomy"]["organs"].as_array().expect("organs");
        assert!(!organs.is_empty() && organs.iter().all(|o| o.get("mesh").is_none()));
        assert_eq!(row["synthetic"], true);
    }

    // Replay the inputs over loopback Zenoh under a new session: the subscriber accepts
    // every message (the envelope's route follows the key) and nothing reaches live keys.
    let inputs: Vec<&same_recordings::RecordedMessage> = recorded
        .iter()
        .filter(|m| {
            m.kind()
                .is_some_and(|k| same_recordings::ReplaySelection::INPUT_KINDS.contains(&k))
        })
        .collect();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let port = free_port();
        let bus = open(Mode::Peer, &[], &[endpoint(port)]).await;
        let replayed = bus
            .subscribe_keyexpr::<AnyMessage>("same/replay/v1/**")
            .await
            .expect("subscribe");
        let live = bus
            .subscribe::<AnyMessage>(&KeyFilter::all())
            .await
            .expect("subscribe");
        let (connect, path) = (endpoint(port), file.clone());
        let status = tokio::task::spawn_blocking(move || {
            Command::new(env!("CARGO_BIN_EXE_same"))
                .args(["--loopback", "--connect", &connect])
                .args(["replay", "--rate", "inf", "--remap-session", "replay-1"])
                .arg(&path)
                .status()
                .expect("run same replay")
        })
        .await
        .expect("join");
        assert!(status.success());
        let mut got = Vec::new();
        while got.len() < inputs.len() {
            match tokio::time::timeout(Duration::from_secs(10), replayed.recv()).await {
                Ok(Some(r)) => got.push(r),
                _ => break,
            }
        }
        assert_eq!(got.len(), inputs.len(), "every input replayed and accepted");
        for (r, m) in got.iter().zip(&inputs) {
            assert_eq!(r.key.session.as_str(), "replay-1");
            assert_eq!(r.message.envelope().route.session.as_str(), "replay-1");
            assert_eq!(
                same_schemas::codec::content(&r.message),
                same_schemas::codec::content(&m.decode().expect("input"))
            );
        }
        assert_eq!(bus.rejected(), 0);
        assert!(
            tokio::time::timeout(Duration::from_millis(300), live.recv())
                .await
                .is_err(),
            "a replay never reaches the live keys"
        );
    });
}
