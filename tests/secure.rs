//! The secure deployment of `deploy/`, for real: a `same router` with TLS (a test CA made by
//! `deploy/tls/make-test-ca.sh`), user/password authentication and the generated
//! default-deny ACL; the agents and clients with the role configs of `deploy/zenoh/secure`.

mod support;

use std::path::{Path, PathBuf};
use std::time::Duration;

use same_agents::acl::{self, RouterFiles};
use same_agents::runtime::liveliness::Presence;
use same_agents::runtime::{Bus, ZenohArgs};
use same_schemas::{
    AgentRole, AnyMessage, KeyFilter, MessageKind, ProbeInitialization, Route, examples,
};
use support::{Running, free_port, spawn};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A secure router on a free port, and the role configs rewritten to reach it.
struct Secure {
    dir: tempfile::TempDir,
    port: u16,
    _router: Running,
}

impl Secure {
    fn up() -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        let tls = dir.path().join("tls");
        let made = std::process::Command::new("bash")
            .arg(repo().join("deploy/tls/make-test-ca.sh"))
            .arg(&tls)
            .output()
            .expect("run make-test-ca.sh");
        assert!(
            made.status.success(),
            "{}",
            String::from_utf8_lossy(&made.stderr)
        );
        let port = free_port();
        let files = RouterFiles {
            listen: format!("tls/127.0.0.1:{port}"),
            certificate: tls.join("router.pem").display().to_string(),
            private_key: tls.join("router.key").display().to_string(),
            dictionary: repo()
                .join("deploy/zenoh/users.example.txt")
                .display()
                .to_string(),
        };
        let deployment = acl::example_deployment().expect("example deployment");
        let config = dir.path().join("router.json5");
        std::fs::write(
            &config,
            serde_json::to_string(&acl::router_config(&deployment, &files)).expect("json"),
        )
        .expect("write router config");
        let router = spawn(&["--zenoh-config", config.to_str().expect("utf-8"), "router"]);
        std::thread::sleep(Duration::from_millis(500));
        Self {
            dir,
            port,
            _router: router,
        }
    }

    /// `deploy/zenoh/secure/<role>.json5`, pointed at this router and CA, with `edit`
    /// applied; returns the rewritten file.
    fn config(&self, role: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
        let path = repo().join(format!("deploy/zenoh/secure/{role}.json5"));
        let text = std::fs::read_to_string(&path).expect("read role config");
        let mut v: serde_json::Value = json5::from_str(&text).expect("json5");
        v["connect"]["endpoints"] = serde_json::json!([format!("tls/localhost:{}", self.port)]);
        v["transport"]["link"]["tls"]["root_ca_certificate"] =
            serde_json::json!(self.dir.path().join("tls/ca.pem"));
        edit(&mut v);
        let out = self
            .dir
            .path()
            .join(format!("{role}-{}.json5", rand_suffix()));
        std::fs::write(&out, v.to_string()).expect("write role config");
        out
    }

    async fn open(
        &self,
        role: &str,
        edit: impl FnOnce(&mut serde_json::Value),
    ) -> anyhow::Result<Bus> {
        let session = ZenohArgs {
            zenoh_config: Some(self.config(role, edit)),
            ..Default::default()
        }
        .open()
        .await?;
        Ok(Bus::new(session, same_agents::producer("same-tests")))
    }
}

fn rand_suffix() -> String {
    same_schemas::MessageId::random().to_string()
}

fn as_user(user: &str) -> impl FnOnce(&mut serde_json::Value) + '_ {
    move |v| v["transport"]["auth"]["usrpwd"]["user"] = serde_json::json!(user)
}

fn route(session: &str) -> Route {
    Route {
        site: "site-a".parse().expect("id"),
        bed: "bed-1".parse().expect("id"),
        session: session.parse().expect("id"),
    }
}

/// Whether `sub` receives a message within `wait`.
async fn receives<T: same_schemas::Decoded>(
    sub: &same_agents::runtime::TypedSubscriber<T>,
    wait: Duration,
) -> bool {
    tokio::time::timeout(wait, sub.recv())
        .await
        .is_ok_and(|r| r.is_some())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_chain_runs_under_tls_authentication_and_the_acl() {
    let net = Secure::up();
    let edge_config = net.config("edge", |_| {});
    let cloud_config = net.config("cloud", |_| {});
    let _edge = spawn(&[
        "--zenoh-config",
        edge_config.to_str().expect("utf-8"),
        "edge",
        "--site",
        "site-a",
        "--bed",
        "bed-1",
    ]);
    let _cloud = spawn(&[
        "--zenoh-config",
        cloud_config.to_str().expect("utf-8"),
        "cloud",
        "--method",
        "lexical",
    ]);
    let recorder = net
        .open("recorder", |_| {})
        .await
        .expect("recorder session");
    for role in [AgentRole::Cloud, AgentRole::Edge] {
        let presence = Presence::watch(recorder.session(), role)
            .await
            .expect("watch");
        assert!(
            support::eventually(Duration::from_secs(60), || presence.any()).await,
            "{role:?} up under the ACL"
        );
    }
    tokio::time::sleep(Duration::from_secs(1)).await;
    // The bedside publishes the observation under the edge's identity.
    let bedside = net.open("edge", |_| {}).await.expect("edge identity");
    let r = route("ward-a-s1");
    let model = same_edge::body::BodyModel::committed().expect("model");
    let observation =
        same_agents::demo::synthetic_observation(&model, bedside.envelope(r.clone(), []))
            .expect("observation");
    bedside
        .publish(&observation)
        .await
        .expect("publish observation");

    let triage = net.config("triage", |_| {});
    let out = tokio::task::spawn_blocking(move || {
        support::run(&[
            "--zenoh-config",
            triage.to_str().expect("utf-8"),
            "triage",
            same_agents::demo::COMPLAINTS[0],
            "--site",
            "site-a",
            "--bed",
            "bed-1",
            "--sender-id",
            "ward-a",
            "--session",
            "ward-a-s1",
            "--wait",
            "60s",
            "--json",
        ])
    })
    .await
    .expect("triage");
    assert!(
        out.status.success(),
        "triage under the ACL: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let answer: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert!(answer["probe_init"]["targets"].is_array());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_acl_denies_what_a_role_does_not_need() {
    let net = Secure::up();
    let recorder = net.open("recorder", |_| {}).await.expect("recorder");
    let triage = net.open("triage", |_| {}).await.expect("triage");
    let edge = net.open("edge", |_| {}).await.expect("edge bed-1");
    let robot_1 = net.open("robot", |_| {}).await.expect("robot bed-1");
    let robot_2 = net
        .open("robot", |v| {
            as_user("robot-site-a-bed-2")(v);
            v["transport"]["auth"]["usrpwd"]["password"] = serde_json::json!("change-me-robot-2");
        })
        .await
        .expect("robot bed-2");

    let observations = recorder
        .subscribe::<AnyMessage>(&KeyFilter::kind(MessageKind::Observation))
        .await
        .expect("subscribe");
    let complaints = recorder
        .subscribe::<AnyMessage>(&KeyFilter::kind(MessageKind::Complaint))
        .await
        .expect("subscribe");
    let other_bed = "same/v1/site-a/bed-1/s-other/probe_init";
    let triage_sees = triage
        .subscribe_keyexpr::<ProbeInitialization>(other_bed)
        .await
        .expect("subscribe");
    let robot_1_sees = robot_1
        .subscribe_keyexpr::<ProbeInitialization>(other_bed)
        .await
        .expect("subscribe");
    let robot_2_sees = robot_2
        .subscribe_keyexpr::<ProbeInitialization>(other_bed)
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_secs(1)).await;

    // A triage identity may put a complaint of its own session, not an observation.
    let own = route("ward-a-s2");
    let AnyMessage::Complaint(mut complaint) = examples::example(MessageKind::Complaint, &own)
    else {
        panic!("example complaint")
    };
    complaint.envelope = triage.envelope(own.clone(), []);
    triage.publish(complaint.as_ref()).await.expect("put");
    let AnyMessage::Observation(mut observation) =
        examples::example(MessageKind::Observation, &own)
    else {
        panic!("example observation")
    };
    observation.envelope = triage.envelope(own.clone(), []);
    triage
        .publish(observation.as_ref())
        .await
        .expect("put (dropped by the router)");
    assert!(
        receives(&complaints, Duration::from_secs(5)).await,
        "the complaint passes"
    );
    assert!(
        !receives(&observations, Duration::from_secs(2)).await,
        "the ACL drops a triage identity's observation"
    );

    // The edge of bed 1 publishes a probe initialization of a session that is not triage's.
    let other = route("s-other");
    let AnyMessage::ProbeInit(mut probe) = examples::example(MessageKind::ProbeInit, &other) else {
        panic!("example probe")
    };
    probe.envelope = edge.envelope(other, []);
    edge.publish(probe.as_ref()).await.expect("put");
    assert!(
        receives(&robot_1_sees, Duration::from_secs(5)).await,
        "bed 1's robot reads it"
    );
    assert!(
        !receives(&triage_sees, Duration::from_secs(1)).await,
        "triage does not read another session's poses"
    );
    assert!(
        !receives(&robot_2_sees, Duration::from_secs(1)).await,
        "bed 2's robot does not read bed 1's poses"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unauthenticated_or_unverified_clients_are_refused() {
    let net = Secure::up();
    assert!(
        net.open("triage", |_| {}).await.is_ok(),
        "the control connects"
    );
    let no_credentials = net
        .open("triage", |v| {
            v["transport"]
                .as_object_mut()
                .expect("transport")
                .remove("auth");
        })
        .await;
    assert!(
        no_credentials.is_err(),
        "a client without credentials is refused"
    );
    let wrong_password = net
        .open("triage", |v| {
            v["transport"]["auth"]["usrpwd"]["password"] = serde_json::json!("wrong");
        })
        .await;
    assert!(wrong_password.is_err(), "a wrong password is refused");
    let no_ca = net
        .open("triage", |v| {
            v["transport"]["link"]["tls"]
                .as_object_mut()
                .expect("tls")
                .remove("root_ca_certificate");
        })
        .await;
    assert!(no_ca.is_err(), "TLS without the test CA fails");
}
