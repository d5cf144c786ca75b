//! The recorder agent over real Zenoh writes a real MCAP file that reads back; `same inspect`
//! summarises it and `same recover` repairs a truncated copy.

mod support;

use std::process::Command;
use std::time::Duration;

use same_agents::recorder::{self, RecorderConfig};
use same_agents::runtime::Mode;
use same_recordings::RecordingReader;
use same_schemas::{AgentId, AnyMessage, KeyFilter, MessageKey, MessageKind, examples};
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
        agent: AgentId::new("rec-test").expect("id"),
    };
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let recording = tokio::spawn(async move {
        recorder::run(&rec_bus, &config, async {
            let _ = stop_rx.await;
        })
        .await
    });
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
    let reader = RecordingReader::open(&report.files[0]).expect("readable MCAP");
    let messages = reader.messages().expect("messages");
    let decoded: Vec<AnyMessage> = messages.iter().filter_map(|m| m.decode().ok()).collect();
    assert_eq!(
        decoded,
        examples::all(&route),
        "every kind recorded exactly as sent, in order"
    );
    assert_eq!(messages.len(), 12, "the bad payload is on record too");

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
    assert_eq!(summary["messages"], 12);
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
    // The one chunk holds all 12 messages: the cut either falls after it (all kept) or in it.
    assert!(kept == 12 || kept == 0, "kept {kept}");
    assert_eq!(r["bytes_in"].as_u64(), Some((bytes.len() * 2 / 3) as u64));
}
