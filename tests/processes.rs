//! The agents as separate processes over loopback Zenoh: `same edge` and `same cloud` (the
//! real binary), with a test client playing triage. A complaint becomes a probe
//! initialization.

mod support;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use same_agents::demo;
use same_agents::runtime::Mode;
use same_agents::runtime::liveliness::Presence;
use same_edge::body::BodyModel;
use same_schemas::{
    AgentId, AgentRole, Complaint, ComplaintId, KeyFilter, MessageKind, ProbeInitialization, Route,
    SCHEMA_VERSION, Sender, SenderRole,
};
use support::{endpoint, free_port, open};

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(args: &[&str]) -> Killed {
    Killed(
        Command::new(env!("CARGO_BIN_EXE_same"))
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn same"),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_complaint_becomes_a_probe_initialization_across_processes() {
    let port = free_port();
    let ep = endpoint(port);
    let _edge = spawn(&[
        "--loopback",
        "--listen",
        &ep,
        "edge",
        "--site",
        "site-p",
        "--bed",
        "bed-9",
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let _cloud = spawn(&[
        "--loopback",
        "--connect",
        &ep,
        "cloud",
        "--method",
        "lexical",
    ]);
    let bus = open(Mode::Peer, std::slice::from_ref(&ep), &[]).await;
    let probes = bus
        .subscribe::<ProbeInitialization>(&KeyFilter::kind(MessageKind::ProbeInit))
        .await
        .expect("subscribe");
    // Wait until both agents are up (their liveliness tokens), then give their subscriptions
    // a moment to propagate.
    for role in [AgentRole::Cloud, AgentRole::Edge] {
        let presence = Presence::watch(bus.session(), role)
            .await
            .expect("watch liveliness");
        assert!(
            support::eventually(Duration::from_secs(60), || presence.any()).await,
            "the {role:?} agent came up"
        );
    }
    tokio::time::sleep(Duration::from_secs(1)).await;

    let route = Route {
        site: "site-p".parse().expect("id"),
        bed: "bed-9".parse().expect("id"),
        session: "s-proc".parse().expect("id"),
    };
    let model = BodyModel::committed().expect("body model");
    let observation =
        demo::synthetic_observation(&model, bus.envelope(route.clone(), [])).expect("observation");
    bus.publish(&observation)
        .await
        .expect("publish observation");
    let complaint = Complaint {
        schema_version: SCHEMA_VERSION,
        envelope: bus.envelope(route.clone(), []),
        complaint_id: ComplaintId::new("c-proc").expect("id"),
        text: demo::COMPLAINTS[0].to_owned(),
        language: "en".into(),
        sender: Sender {
            role: SenderRole::Triage,
            id: AgentId::new("triage-test").expect("id"),
        },
    };
    bus.publish(&complaint).await.expect("publish complaint");

    let got = tokio::time::timeout(Duration::from_secs(60), probes.recv())
        .await
        .expect("a probe initialization within a minute")
        .expect("subscriber open");
    assert_eq!(got.key.session.as_str(), "s-proc");
    assert!(!got.message.targets.is_empty());
    assert!(got.message.targets.iter().all(|t| t.candidates.len() <= 3));
    assert!(got.message.synthetic);
}
