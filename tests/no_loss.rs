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
        signing_key: None,
    };
    let support::InProcess {
        stop: stop_tx,
        task: recording,
    } = support::run_recorder(rec_bus, config);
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

/// A grounded liver target on `route`, as the cloud agent would publish it.
fn liver_target(bus: &same_agents::runtime::Bus, route: &Route) -> same_schemas::GroundedTarget {
    let AnyMessage::Target(mut t) = examples::example(MessageKind::Target, route) else {
        unreachable!("the target example is a target")
    };
    t.envelope = bus.envelope(route.clone(), []);
    t.primary.organ = same_schemas::OrganKey::new("liver").expect("organ");
    t.primary.locations.truncate(0);
    t.primary.locations.push(same_schemas::RankedLocation {
        location: same_schemas::LocationKey::WHOLE,
        score: 1.0,
    });
    t.secondary.clear();
    *t
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sixteen_observations_published_at_once_for_one_bed_each_end_their_session() {
    use same_agents::edge_agent::{EdgeAgent, EdgeConfig};
    use same_agents::edge_stages::EdgeStages;

    const SESSIONS: usize = 16;
    let port = free_port();
    let _router = open(Mode::Router, &[], &[endpoint(port)]).await;
    let edge_bus = open(Mode::Client, &[endpoint(port)], &[]).await;
    let stages = std::sync::Arc::new(EdgeStages::committed().expect("stages"));
    let agent = EdgeAgent::new(
        edge_bus,
        stages,
        "site-o".parse().expect("id"),
        "bed-1".parse().expect("id"),
        AgentId::new("edge-o").expect("id"),
        EdgeConfig::default(),
    )
    .await
    .expect("edge agent");
    let support::InProcess {
        stop: stop_tx,
        task: edge,
    } = support::run_edge(agent).await;

    let bus = open(Mode::Client, &[endpoint(port)], &[]).await;
    let answers = bus
        .subscribe::<AnyMessage>(&KeyFilter::all())
        .await
        .expect("subscribe");
    let (answer_tx, mut answer_rx) = tokio::sync::mpsc::unbounded_channel();
    let drain = tokio::spawn(async move {
        while let Some(r) = answers.recv().await {
            if matches!(r.message, AnyMessage::ProbeInit(_) | AnyMessage::Error(_))
                && answer_tx.send(r).is_err()
            {
                break;
            }
        }
    });
    tokio::time::sleep(Duration::from_millis(500)).await;

    // Sixteen observations at once, each from its own client session (plain puts, as a
    // camera pipeline or another client would publish them), then one target per session.
    let model = same_edge::body::BodyModel::committed().expect("body model");
    let sessions: Vec<Route> = (0..SESSIONS)
        .map(|i| {
            let mut r = examples::route();
            r.site = "site-o".parse().expect("id");
            r.bed = "bed-1".parse().expect("id");
            r.session = SessionId::new(format!("obs-{i}")).expect("id");
            r
        })
        .collect();
    let mut publishers = Vec::new();
    for route in &sessions {
        let publisher = open(Mode::Client, &[endpoint(port)], &[]).await;
        let mut observation =
            same_agents::demo::synthetic_observation(&model, publisher.envelope(route.clone(), []))
                .expect("observation");
        observation.skin = None;
        publishers.push((publisher, observation));
    }
    let puts = publishers.into_iter().map(|(publisher, observation)| {
        tokio::spawn(async move {
            publisher.publish(&observation).await.expect("publish");
            publisher
        })
    });
    let mut keep = Vec::new();
    for p in puts {
        keep.push(p.await.expect("join"));
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    for route in &sessions {
        bus.publish(&liver_target(&bus, route))
            .await
            .expect("target");
    }

    let mut ended = BTreeSet::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(300);
    while ended.len() < SESSIONS {
        let Ok(Some(r)) = tokio::time::timeout_at(deadline, answer_rx.recv()).await else {
            break;
        };
        if let AnyMessage::Error(e) = &r.message {
            eprintln!("session {} ended in an error: {}", r.key.session, e.text);
        }
        ended.insert(r.key.session.to_string());
    }
    let missing: Vec<String> = sessions
        .iter()
        .map(|r| r.session.to_string())
        .filter(|s| !ended.contains(s))
        .collect();
    assert!(missing.is_empty(), "sessions that never ended: {missing:?}");
    let _ = stop_tx.send(());
    edge.await.expect("join").expect("edge agent");
    drain.abort();
    drop(keep);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reader_that_stops_early_ends_watch_cleanly() {
    let port = free_port();
    let _router = open(Mode::Router, &[], &[endpoint(port)]).await;
    let ep = endpoint(port);
    let mut watch = support::spawn_piped(&[
        "--mode",
        "client",
        "--no-multicast",
        "--connect",
        &ep,
        "watch",
        "--json",
    ]);
    let bus = open(Mode::Client, &[endpoint(port)], &[]).await;
    let route = examples::route();
    let mut lines = watch.lines();
    // Publish until the watcher has printed one line (it may subscribe after the first
    // puts), then close the pipe, as `| head -1` does, and publish on: its next write meets
    // the closed pipe.
    let (read_tx, mut read_rx) = tokio::sync::oneshot::channel();
    std::thread::spawn(move || {
        let line = lines.next();
        drop(lines);
        let _ = read_tx.send(line.is_some_and(|l| l.is_ok()));
    });
    let mut n = 0;
    let mut read = None;
    let status = loop {
        let (key, bytes, _) = complaint(&route, n);
        bus.put_raw(&key, bytes).await.expect("put");
        n += 1;
        if read.is_none() {
            read = read_rx.try_recv().ok();
        }
        if let Some(status) = watch.0.try_wait().expect("wait") {
            break Some(status);
        }
        if n > 1200 {
            break None;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    if read.is_none() {
        read = read_rx.await.ok();
    }
    assert_eq!(read, Some(true), "one line read before the pipe closed");
    let status = status.expect("same watch ends once its reader has gone");
    assert!(
        status.success(),
        "a closed pipe is not a failure: {status:?}"
    );
}
