//! The agents as separate processes of the real `same` binary over loopback Zenoh, around a
//! `same router`: triage to robot with the default dense (MiniLM) grounding, one complaint
//! with the local LLM on, and, with the BM25 grounder where only the transport is under test,
//! a cloud agent that restarts, a robot that starts late and a flood of complaints across
//! many beds.

mod support;

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use same_agents::demo;
use same_agents::edge_agent::{self, EdgeAgent, EdgeConfig};
use same_agents::edge_stages::EdgeStages;
use same_agents::runtime::liveliness::Presence;
use same_agents::runtime::{Bus, Mode};
use same_edge::body::BodyModel;
use same_schemas::{
    AgentId, AgentRole, AnyMessage, ErrorCause, KeyFilter, MessageKind, ProbeInitialization, Route,
};
use support::{Running, complaint, endpoint, free_port, open, spawn, spawn_piped};

/// Held by the tests whose cloud agent loads a model, one at a time.
static HEAVY: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// A router and the client flags that reach it.
struct Net {
    _router: Running,
    ep: String,
}

impl Net {
    fn up() -> Self {
        let ep = endpoint(free_port());
        let router = spawn(&["--loopback", "--listen", &ep, "router"]);
        std::thread::sleep(Duration::from_millis(300));
        Self {
            _router: router,
            ep,
        }
    }

    /// `same` arguments for a client of this router, then `verb`.
    fn args<'a>(&'a self, verb: &[&'a str]) -> Vec<&'a str> {
        let mut a = vec!["--mode", "client", "--no-multicast", "--connect", &self.ep];
        a.extend_from_slice(verb);
        a
    }

    async fn client(&self) -> Bus {
        open(Mode::Client, std::slice::from_ref(&self.ep), &[]).await
    }
}

fn route(site: &str, bed: &str, session: &str) -> Route {
    Route {
        site: site.parse().expect("id"),
        bed: bed.parse().expect("id"),
        session: session.parse().expect("id"),
    }
}

async fn wait_for(bus: &Bus, role: AgentRole, alive: bool) {
    let presence = Presence::watch(bus.session(), role)
        .await
        .expect("watch liveliness");
    assert!(
        // Generous: the model-loading agents of the other tests share the 2 cores.
        support::eventually(Duration::from_secs(150), || presence.any() == alive).await,
        "the {role:?} agent is {}",
        if alive { "up" } else { "down" }
    );
}

/// Publishes a synthetic observation (body model, skin mesh included) for `route`.
async fn publish_observation(bus: &Bus, route: &Route) {
    let model = BodyModel::committed().expect("body model");
    let observation =
        demo::synthetic_observation(&model, bus.envelope(route.clone(), [])).expect("observation");
    bus.publish(&observation)
        .await
        .expect("publish observation");
}

fn json_lines(robot: &mut Running, n: usize) -> Vec<serde_json::Value> {
    robot
        .lines()
        .take(n)
        .map(|l| serde_json::from_str(&l.expect("robot output")).expect("a JSON line"))
        .collect()
}

/// The default path: `same cloud` as deployed (dense MiniLM grounding over the committed
/// database, no `--method`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn triage_gets_a_probe_initialization_that_the_robot_executes() {
    if !support::dense_ready() {
        return;
    }
    let _heavy = HEAVY.lock().await;
    let net = Net::up();
    let _edge = spawn(&net.args(&["edge", "--site", "site-p", "--bed", "bed-1"]));
    let _cloud = spawn(&net.args(&["cloud"]));
    let mut robot = spawn_piped(&net.args(&[
        "robot", "--site", "site-p", "--bed", "bed-1", "--count", "1", "--json", "--ros",
    ]));
    let bus = net.client().await;
    for role in [AgentRole::Cloud, AgentRole::Edge, AgentRole::Robot] {
        wait_for(&bus, role, true).await;
    }
    let outcomes = bus
        .subscribe::<same_schemas::Outcome>(&KeyFilter::kind(MessageKind::Outcome))
        .await
        .expect("subscribe");
    let ros = bus
        .session()
        .declare_subscriber("same/ros/site_p/bed_1/probe_poses")
        .await
        .expect("subscribe to the ROS key");
    tokio::time::sleep(Duration::from_millis(500)).await;
    publish_observation(&bus, &route("site-p", "bed-1", "s-triage")).await;

    let triage = tokio::task::spawn_blocking({
        let args: Vec<String> = net
            .args(&[
                "triage",
                demo::COMPLAINTS[0],
                "--site",
                "site-p",
                "--bed",
                "bed-1",
                "--session",
                "s-triage",
                "--wait",
                "60s",
                "--json",
            ])
            .into_iter()
            .map(str::to_owned)
            .collect();
        move || support::run(&args.iter().map(String::as_str).collect::<Vec<_>>())
    })
    .await
    .expect("triage ran");
    assert!(
        triage.status.success(),
        "same triage: {}",
        String::from_utf8_lossy(&triage.stdout)
    );
    let answer: serde_json::Value = serde_json::from_slice(&triage.stdout).expect("triage JSON");
    let probe_id = answer["probe_init"]["envelope"]["message_id"].clone();
    assert_eq!(answer["target"]["primary"]["organ"], "liver");
    assert_eq!(
        answer["target"]["method"]["mode"], "retrieval",
        "dense, no LLM"
    );
    let assets = answer["target"]["envelope"]["assets"].to_string();
    assert!(
        assets.contains("minilm"),
        "the MiniLM model is named: {assets}"
    );
    assert!(probe_id.is_string());

    let lines = tokio::task::spawn_blocking(move || json_lines(&mut robot, 1))
        .await
        .expect("robot output");
    assert_eq!(lines[0]["executed"], true, "{}", lines[0]);
    assert_eq!(lines[0]["probe_init"], probe_id);
    let outcome = tokio::time::timeout(Duration::from_secs(10), outcomes.recv())
        .await
        .expect("an outcome")
        .expect("subscriber open");
    assert_eq!(
        serde_json::json!(outcome.message.probe_init_message),
        probe_id
    );
    let sample = tokio::time::timeout(Duration::from_secs(10), ros.recv_async())
        .await
        .expect("the ROS poses")
        .expect("subscriber open");
    let poses: same_schemas::cdr::PoseArray =
        same_schemas::cdr::decode(&sample.payload().to_bytes()).expect("CDR PoseArray");
    assert!(!poses.poses.is_empty());
}

/// One complaint through `same cloud --llm on`: the target says the local LLM refined it and
/// names the model, and the edge still answers with a probe initialization.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_complaint_with_the_llm_on_crosses_the_processes() {
    if !support::llm_ready() {
        return;
    }
    // SmolLM2 takes the cores for a while: not beside the other model-loading test.
    let _heavy = HEAVY.lock().await;
    let net = Net::up();
    let _edge = spawn(&net.args(&["edge", "--site", "site-m", "--bed", "bed-1"]));
    // SmolLM2 on 2 busy cores: seconds per complaint, so a generous budget.
    let _cloud = spawn(&net.args(&["cloud", "--llm", "on", "--timeout-s", "240"]));
    let bus = net.client().await;
    for role in [AgentRole::Cloud, AgentRole::Edge] {
        wait_for(&bus, role, true).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    publish_observation(&bus, &route("site-m", "bed-1", "s-llm")).await;
    let args: Vec<String> = net
        .args(&[
            "triage",
            demo::COMPLAINTS[0],
            "--site",
            "site-m",
            "--bed",
            "bed-1",
            "--session",
            "s-llm",
            "--wait",
            "300s",
            "--json",
        ])
        .into_iter()
        .map(str::to_owned)
        .collect();
    let triage = tokio::task::spawn_blocking(move || {
        support::run(&args.iter().map(String::as_str).collect::<Vec<_>>())
    })
    .await
    .expect("triage ran");
    let answer: serde_json::Value = serde_json::from_slice(&triage.stdout).expect("triage JSON");
    assert!(triage.status.success(), "same triage: {answer:#}");
    let target = &answer["target"];
    assert_eq!(target["method"]["mode"], "retrieval_llm", "{target:#}");
    assert!(
        target["method"]["model"]
            .as_str()
            .is_some_and(|m| m.to_lowercase().contains("smollm2")),
        "{target:#}"
    );
    assert_eq!(target["primary"]["organ"], "liver", "{target:#}");
    assert!(answer["probe_init"]["envelope"]["message_id"].is_string());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restarted_cloud_agent_serves_the_next_complaint() {
    let net = Net::up();
    let edge_args = [
        "edge",
        "--site",
        "site-r",
        "--bed",
        "bed-1",
        "--agent-id",
        "edge-r",
    ];
    let _edge = spawn(&net.args(&edge_args));
    let cloud_args = net.args(&["cloud", "--method", "lexical", "--agent-id", "cloud-r"]);
    let cloud = spawn(&cloud_args);
    let bus = net.client().await;
    wait_for(&bus, AgentRole::Edge, true).await;
    wait_for(&bus, AgentRole::Cloud, true).await;
    let edge_sees_cloud = |alive: bool| {
        let bus = bus.clone();
        async move {
            let edge = AgentId::new("edge-r").expect("id");
            let deadline = tokio::time::Instant::now() + Duration::from_secs(30);
            while tokio::time::Instant::now() < deadline {
                let status = bus
                    .status(AgentRole::Edge, &edge, Duration::from_secs(2))
                    .await;
                if let Ok(Some(s)) = status
                    && s.cloud_present == Some(alive)
                    && s.warnings.iter().any(|w| w.contains("cloud agent")) != alive
                {
                    return true;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            false
        }
    };
    assert!(
        edge_sees_cloud(true).await,
        "the edge's status shows the cloud agent"
    );
    drop(cloud);
    // The liveliness token goes with the process, and the edge agent notices.
    wait_for(&bus, AgentRole::Cloud, false).await;
    assert!(
        edge_sees_cloud(false).await,
        "the edge's status warns that no cloud agent is alive"
    );
    let _cloud = spawn(&cloud_args);
    wait_for(&bus, AgentRole::Cloud, true).await;
    assert!(
        edge_sees_cloud(true).await,
        "the edge sees the restarted cloud agent"
    );
    tokio::time::sleep(Duration::from_millis(500)).await;

    let r = route("site-r", "bed-1", "s-restart");
    let probes = bus
        .subscribe::<ProbeInitialization>(&KeyFilter::kind(MessageKind::ProbeInit))
        .await
        .expect("subscribe");
    publish_observation(&bus, &r).await;
    bus.publish(&complaint(&bus, &r, demo::COMPLAINTS[1]))
        .await
        .expect("publish");
    let got = tokio::time::timeout(Duration::from_secs(60), probes.recv())
        .await
        .expect("a probe initialization after the restart")
        .expect("subscriber open");
    assert_eq!(got.key.session.as_str(), "s-restart");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_starts_late_gets_the_latest_state() {
    let net = Net::up();
    let _edge = spawn(&net.args(&["edge", "--site", "site-l", "--bed", "bed-1"]));
    let _cloud = spawn(&net.args(&["cloud", "--method", "lexical"]));
    let bus = net.client().await;
    wait_for(&bus, AgentRole::Edge, true).await;
    wait_for(&bus, AgentRole::Cloud, true).await;
    let probes = bus
        .subscribe::<ProbeInitialization>(&KeyFilter::kind(MessageKind::ProbeInit))
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let r = route("site-l", "bed-1", "s-late");
    publish_observation(&bus, &r).await;
    bus.publish(&complaint(&bus, &r, demo::COMPLAINTS[0]))
        .await
        .expect("publish");
    let published = tokio::time::timeout(Duration::from_secs(60), probes.recv())
        .await
        .expect("a probe initialization")
        .expect("subscriber open");

    // Only now does the robot start: it must still get that probe initialization.
    let mut robot = spawn_piped(&net.args(&[
        "robot", "--site", "site-l", "--bed", "bed-1", "--count", "1", "--json",
    ]));
    let lines = tokio::task::spawn_blocking(move || json_lines(&mut robot, 1))
        .await
        .expect("robot output");
    assert_eq!(
        lines[0]["probe_init"],
        serde_json::json!(published.message.envelope.message_id)
    );
}

/// 200 complaints at once across 20 beds, against a cloud agent with a 4-deep queue: every
/// complaint gets a probe initialization or an explicit refusal (busy, or a stage error),
/// none is lost, and the cloud agent's memory stays bounded. (Pipeline messages are put with
/// `CongestionControl::Block`, `runtime::qos`: with Zenoh's default `Drop`, part of such a
/// burst used to vanish in the router's queues.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_complaints_is_answered_or_refused_never_lost() {
    const BEDS: usize = 20;
    const PER_BED: usize = 10;
    let net = Net::up();
    let cloud = spawn(&net.args(&["cloud", "--method", "lexical", "--queue", "4"]));
    let bus = net.client().await;
    wait_for(&bus, AgentRole::Cloud, true).await;
    let rss_before = cloud.rss_bytes();

    // The 20 edge agents run in this process, each on its own real Zenoh session.
    let stages = std::sync::Arc::new(EdgeStages::committed().expect("stages"));
    let (stop_tx, _) = tokio::sync::broadcast::channel::<()>(1);
    let mut edges = Vec::new();
    for b in 0..BEDS {
        let edge_bus = net.client().await;
        let agent = EdgeAgent::new(
            edge_bus,
            stages.clone(),
            "site-f".parse().expect("id"),
            format!("bed-{b}").parse().expect("id"),
            AgentId::new(format!("edge-f-{b}")).expect("id"),
            EdgeConfig::default(),
        )
        .await
        .expect("edge agent");
        let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
        let mut stop = stop_tx.subscribe();
        edges.push(tokio::spawn(edge_agent::run(
            agent,
            move || {
                let _ = ready_tx.send(());
            },
            async move {
                let _ = stop.recv().await;
            },
        )));
        ready_rx.await.expect("edge ready");
    }
    let answers = bus
        .subscribe::<AnyMessage>(&KeyFilter::all())
        .await
        .expect("subscribe");
    // Drain the subscriber while publishing: a subscriber that is not read blocks its
    // session once its queue is full.
    let (answer_tx, mut answer_rx) = tokio::sync::mpsc::unbounded_channel();
    let drain = tokio::spawn(async move {
        while let Some(r) = answers.recv().await {
            if matches!(
                r.message,
                AnyMessage::Target(_) | AnyMessage::ProbeInit(_) | AnyMessage::Error(_)
            ) && answer_tx.send(r.message).is_err()
            {
                break;
            }
        }
    });
    tokio::time::sleep(Duration::from_secs(1)).await;

    let mut expected = BTreeSet::new();
    let model = BodyModel::committed().expect("body model");
    let mut observation =
        demo::synthetic_observation(&model, bus.envelope(route("a", "b", "c"), []))
            .expect("observation");
    observation.skin = None;
    for b in 0..BEDS {
        let bed = format!("bed-{b}");
        for i in 0..PER_BED {
            observation.envelope = bus.envelope(route("site-f", &bed, &format!("s-{b}-{i}")), []);
            bus.publish(&observation)
                .await
                .expect("publish observation");
        }
    }
    for b in 0..BEDS {
        let bed = format!("bed-{b}");
        for i in 0..PER_BED {
            let r = route("site-f", &bed, &format!("s-{b}-{i}"));
            let c = complaint(&bus, &r, demo::COMPLAINTS[(b + i) % 2]);
            expected.insert(c.envelope.message_id.clone());
            bus.publish(&c).await.expect("publish");
        }
    }

    // Follow each complaint's chain: complaint -> target -> probe, or an error on the way.
    // Messages may arrive in any order across publishers (a probe before its target), so
    // the chains are resolved from everything seen so far.
    let mut target_of = BTreeMap::new();
    let mut probe_parents = Vec::new();
    let mut errors = Vec::new();
    let settle = |target_of: &BTreeMap<_, _>, probe_parents: &[Vec<_>], errors: &[(_, _)]| {
        let mut settled = BTreeMap::new();
        for parents in probe_parents {
            if let Some(c) = parents.iter().find_map(|m| target_of.get(m)) {
                settled.insert(Clone::clone(c), "probe");
            }
        }
        for (about, cause) in errors {
            let complaint = target_of
                .get(about)
                .cloned()
                .unwrap_or_else(|| Clone::clone(about));
            let label = if *cause == ErrorCause::Busy {
                "busy"
            } else {
                "error"
            };
            settled.entry(complaint).or_insert(label);
        }
        settled
    };
    let deadline = tokio::time::Instant::now() + Duration::from_secs(120);
    let mut settled = BTreeMap::new();
    while expected.iter().any(|c| !settled.contains_key(c)) {
        let Ok(Some(message)) = tokio::time::timeout_at(deadline, answer_rx.recv()).await else {
            break;
        };
        match message {
            AnyMessage::Target(t) => {
                target_of.insert(t.envelope.message_id.clone(), t.complaint_message.clone());
            }
            AnyMessage::ProbeInit(p) => probe_parents.push(p.envelope.parents.clone()),
            AnyMessage::Error(e) => {
                errors.push((
                    e.message_id.clone().expect("errors name their input"),
                    e.cause,
                ));
            }
            _ => continue,
        }
        settled = settle(&target_of, &probe_parents, &errors);
    }
    drain.abort();
    let _ = stop_tx.send(());
    for e in edges {
        e.await.expect("edge task").expect("edge agent");
    }
    let lost: Vec<_> = expected
        .iter()
        .filter(|c| !settled.contains_key(*c))
        .collect();
    let lost_with_target = lost
        .iter()
        .filter(|c| target_of.values().any(|v| v == **c))
        .count();
    assert!(
        lost.is_empty(),
        "{} complaints lost ({lost_with_target} of them grounded, {} probes and {} errors seen)",
        lost.len(),
        probe_parents.len(),
        errors.len()
    );
    let probes = settled.values().filter(|v| **v == "probe").count();
    let busy = settled.values().filter(|v| **v == "busy").count();
    assert!(probes > 0, "some complaints were served");
    assert!(
        busy > 0,
        "a 4-deep queue refuses part of a 200-complaint burst"
    );
    if let (Some(before), Some(after)) = (rss_before, cloud.rss_bytes()) {
        assert!(
            after < before + 200 * 1024 * 1024,
            "the cloud agent grew from {before} to {after} bytes"
        );
    }
}
