//! Nothing lost, nothing twice: concurrent publishers through a router, with SAMe's QoS, and
//! the recorder holds every message exactly once, read back by the project's reader and by
//! the independent Python `mcap` reader (with CRC checks); and an edge agent answers every
//! one of many observations published at once for one bed.

mod support;

use std::collections::{BTreeSet, HashMap};
use std::time::Duration;

use same_agents::recorder::{self, RecorderConfig};
use same_agents::runtime::Mode;
use same_recordings::RecordingReader;
use same_schemas::{
    AgentId, AnyMessage, Envelope, KeyFilter, MessageKey, MessageKind, Route, SessionId, examples,
};
use support::{endpoint, free_port, open, python, run_script};

const PUBLISHERS: usize = 3;
const PER_PUBLISHER: usize = 800;

/// A valid complaint on `route`, numbered `n`: its key, its bytes and its message id.
fn complaint(route: &Route, n: usize) -> (String, Vec<u8>, String) {
    let AnyMessage::Complaint(mut c) = examples::example(MessageKind::Complaint, route) else {
        unreachable!("the complaint example is a complaint")
    };
    c.envelope = Envelope::new(route.clone(), examples::producer());
    c.text = format!("pain number {n} under the right ribs");
    let id = c.envelope.message_id.to_string();
    let key = MessageKey::for_route(route, MessageKind::Complaint).to_string();
    (key, AnyMessage::from(*c).encode().expect("encode"), id)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_concurrent_publishers_lose_nothing_in_the_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let _router = open(Mode::Router, &[], &[endpoint(port)]).await;
    let rec_bus = open(Mode::Client, &[endpoint(port)], &[]).await;
    let config = RecorderConfig {
        keyexpr: KeyFilter::all().to_string(),
        out_dir: dir.path().to_path_buf(),
        prefix: "loss".into(),
        max_file_bytes: 256 * 1024 * 1024,
        idle_close: recorder::IDLE_CLOSE,
        scenes: false,
        agent: AgentId::new("rec-loss").expect("id"),
    };
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let recording = tokio::spawn(async move {
        recorder::run(&rec_bus, &config, async {
            let _ = stop_rx.await;
        })
        .await
    });
    tokio::time::sleep(Duration::from_millis(800)).await;

    // Each publisher is its own client session, sending as fast as it can with the QoS of
    // SAMe's own publishers (`runtime::qos`: reliable, blocking, one priority).
    let mut sent = Vec::new();
    let mut tasks = Vec::new();
    for p in 0..PUBLISHERS {
        let bus = open(Mode::Client, &[endpoint(port)], &[]).await;
        let mut route = examples::route();
        route.session = SessionId::new(format!("loss-{p}")).expect("id");
        let batch: Vec<_> = (0..PER_PUBLISHER).map(|n| complaint(&route, n)).collect();
        sent.extend(batch.iter().map(|(_, _, id)| id.clone()));
        tasks.push(tokio::spawn(async move {
            for (key, bytes, _) in batch {
                bus.put_raw(&key, bytes).await.expect("put");
            }
            bus
        }));
    }
    let mut publishers = Vec::new();
    for t in tasks {
        publishers.push(t.await.expect("join"));
    }
    // Let the last samples land (no timing assertion: the counts below are what is checked).
    tokio::time::sleep(Duration::from_secs(2)).await;
    stop_tx.send(()).expect("stop");
    let report = recording.await.expect("join").expect("recorder");
    drop(publishers);

    let mut seen: HashMap<String, usize> = HashMap::new();
    for file in &report.files {
        let reader = RecordingReader::open(file).expect("readable MCAP");
        for m in reader.messages().expect("messages") {
            if let Ok(AnyMessage::Complaint(c)) = m.decode() {
                *seen.entry(c.envelope.message_id.to_string()).or_default() += 1;
            }
        }
    }
    let lost = sent.iter().filter(|id| !seen.contains_key(*id)).count();
    let duplicated = seen.values().filter(|&&n| n > 1).count();
    assert_eq!(
        (lost, duplicated),
        (0, 0),
        "{} sent, {} recorded (the recorder says {} messages, {} second copies dropped)",
        sent.len(),
        seen.len(),
        report.messages,
        report.duplicates
    );
    assert_eq!(report.messages, sent.len() as u64);
    assert_eq!((report.missed, report.overloaded), (0, 0));

    // The independent reader, with CRC checks, agrees id for id.
    let Some(python) = python() else { return };
    let files: Vec<&std::ffi::OsStr> = report.files.iter().map(|f| f.as_os_str()).collect();
    let v = run_script(&python, "mcap_ids.py", &files);
    let ids: BTreeSet<&str> = v["ids"]["complaint"]
        .as_array()
        .expect("complaint ids")
        .iter()
        .filter_map(|id| id.as_str())
        .collect();
    assert_eq!(v["by_kind"]["complaint"]["messages"], sent.len());
    assert_eq!(
        ids,
        sent.iter().map(String::as_str).collect::<BTreeSet<_>>()
    );
}
