//! The access-control policy of a SAMe deployment, derived from the key expressions of
//! `same_schemas::keys`, so that the policy and the keys cannot drift apart.
//!
//! The policy is default-deny. Each identity (a user name of the router's user/password
//! dictionary) gets exactly the reads and writes of its role:
//!
//! | role | writes | reads |
//! |---|---|---|
//! | `cloud` | `target`, `error` of every bed | `complaint`, `command` of every bed |
//! | `edge-<site>-<bed>` | `camera`, `observation`, `body`, `anatomy`, `probe_init`, `error`, the bed's latest-state queryable | `observation`, `camera`, `target`, `command` of its bed; its ROS camera topics (`same/ros/<site'>/<bed'>/camera/**`); recorders' and cloud agents' liveliness |
//! | `triage-<name>` | `complaint`, `command` of its own sessions (`<name>-...`) | `target`, `probe_init`, `error` of its own sessions; status |
//! | `robot-<site>-<bed>` | `outcome`, `command` of its bed; its ROS pose key | `probe_init`, `anatomy`, `error` of its bed; status |
//! | `recorder` | nothing | everything under `same/**` |
//! | `replay` | `same/replay/**` only | nothing |
//!
//! Every role also declares its liveliness token and serves its status queryable. A triage
//! identity owns the sessions whose id starts with its name and a dash, which `same triage`
//! uses for the sessions it creates.
//!
//! Zenoh's advanced publishers and subscribers (history, recovery, detection) use keys below
//! the data key (`<key>/@adv/...`), so every rule covers `<key>/**`.

use same_schemas::{AgentRole, BedId, MessageKind, SiteId, keys};
use serde_json::{Value, json};

/// Zenoh messages a reader sends (ingress at the router) on the keys it reads.
const READ_INGRESS: &[&str] = &[
    "declare_subscriber",
    "query",
    "declare_liveliness_subscriber",
    "liveliness_query",
    "liveliness_token",
];
/// Zenoh messages the router forwards (egress) to a reader.
const READ_EGRESS: &[&str] = &["put", "delete", "reply", "liveliness_token"];
/// Zenoh messages a writer sends on the keys it writes (its advanced publishers' caches
/// are queryables that reply to history queries).
const WRITE_INGRESS: &[&str] = &[
    "put",
    "delete",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];
/// Zenoh messages a queryable's owner sends on the keys it serves.
const SERVE_INGRESS: &[&str] = &["declare_queryable", "reply"];
/// Zenoh messages the router forwards to a queryable's owner.
const SERVE_EGRESS: &[&str] = &["query"];
/// Zenoh messages the router forwards to a writer: history queries for its cache and the
/// subscriber and liveliness declarations that tell it who listens.
const WRITE_EGRESS: &[&str] = &[
    "query",
    "declare_subscriber",
    "liveliness_token",
    "reply",
    "put",
];

/// One site and its beds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Site {
    pub site: SiteId,
    pub beds: Vec<BedId>,
}

/// Who may connect to a deployment's routers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Deployment {
    pub sites: Vec<Site>,
    /// Triage identities' names: user `triage-<name>`, sessions `<name>-...`.
    pub triage: Vec<String>,
}

/// The user name of a role instance.
pub fn edge_user(site: &SiteId, bed: &BedId) -> String {
    format!("edge-{site}-{bed}")
}

/// The user name of a bed's robot.
pub fn robot_user(site: &SiteId, bed: &BedId) -> String {
    format!("robot-{site}-{bed}")
}

/// The user name of a triage identity.
pub fn triage_user(name: &str) -> String {
    format!("triage-{name}")
}

fn data(site: &str, bed: &str, session: &str, kinds: &[MessageKind]) -> Vec<String> {
    kinds
        .iter()
        .map(|&k| keys::data_pattern(site, bed, session, k))
        .collect()
}

/// The rules and subject of one identity.
struct Grant {
    user: String,
    reads: Vec<String>,
    writes: Vec<String>,
    serves: Vec<String>,
}

impl Grant {
    /// An identity of `role` that may declare its liveliness token and serve its status.
    fn new(user: String, role: AgentRole) -> Self {
        Self {
            user,
            reads: Vec::new(),
            writes: vec![keys::liveliness_tree(role)],
            serves: vec![keys::status_tree(role)],
        }
    }

    fn rules(&self, id: &str) -> Vec<Value> {
        let rule = |suffix: &str, flow: &str, messages: &[&str], keys: &[String]| {
            json!({
                "id": format!("{id}-{suffix}"),
                "permission": "allow",
                "flows": [flow],
                "messages": messages,
                "key_exprs": keys,
            })
        };
        let mut rules = Vec::new();
        if !self.reads.is_empty() {
            rules.push(rule("read-in", "ingress", READ_INGRESS, &self.reads));
            rules.push(rule("read-out", "egress", READ_EGRESS, &self.reads));
        }
        if !self.writes.is_empty() {
            rules.push(rule("write-in", "ingress", WRITE_INGRESS, &self.writes));
            rules.push(rule("write-out", "egress", WRITE_EGRESS, &self.writes));
        }
        if !self.serves.is_empty() {
            rules.push(rule("serve-in", "ingress", SERVE_INGRESS, &self.serves));
            rules.push(rule("serve-out", "egress", SERVE_EGRESS, &self.serves));
        }
        rules
    }
}

fn grants(d: &Deployment) -> Vec<Grant> {
    use MessageKind as K;
    let mut grants = Vec::new();

    let mut cloud = Grant::new("cloud".into(), AgentRole::Cloud);
    cloud.reads = data("*", "*", "*", &[K::Complaint, K::Command]);
    cloud
        .writes
        .extend(data("*", "*", "*", &[K::Target, K::Error]));
    grants.push(cloud);

    for site in &d.sites {
        let s = site.site.as_str();
        for bed in &site.beds {
            let b = bed.as_str();
            let mut edge = Grant::new(edge_user(&site.site, bed), AgentRole::Edge);
            edge.reads = data(
                s,
                b,
                "*",
                &[K::Observation, K::Camera, K::Target, K::Command],
            );
            for watched in [AgentRole::Recorder, AgentRole::Cloud] {
                edge.reads.push(keys::liveliness_tree(watched));
            }
            // The bed camera's ROS 2 topics, through the bridge.
            edge.reads
                .push(keys::below(&keys::ros_camera_prefix(&site.site, bed)));
            // The bedside turns camera frames into observations and fitted bodies, and
            // publishes both so that they are recorded; a ROS camera's frame is published
            // as the session's `camera` message.
            edge.writes.extend(data(
                s,
                b,
                "*",
                &[
                    K::Camera,
                    K::Observation,
                    K::Body,
                    K::Anatomy,
                    K::ProbeInit,
                    K::Error,
                ],
            ));
            // The bed's latest-state queryable.
            edge.serves.push(keys::bed_pattern(&site.site, bed));
            grants.push(edge);

            let mut robot = Grant::new(robot_user(&site.site, bed), AgentRole::Robot);
            robot.reads = data(s, b, "*", &[K::ProbeInit, K::Anatomy, K::Error]);
            robot.reads.push(keys::STATUS_ALL.into());
            robot
                .writes
                .extend(data(s, b, "*", &[K::Outcome, K::Command]));
            robot
                .writes
                .push(keys::below(&keys::ros_probe_poses(&site.site, bed)));
            grants.push(robot);
        }
    }

    for name in &d.triage {
        let session = format!("{name}-$*");
        let mut triage = Grant::new(triage_user(name), AgentRole::Triage);
        triage.reads = data("*", "*", &session, &[K::Target, K::ProbeInit, K::Error]);
        triage.reads.push(keys::STATUS_ALL.into());
        triage
            .writes
            .extend(data("*", "*", &session, &[K::Complaint, K::Command]));
        grants.push(triage);
    }

    let mut recorder = Grant::new("recorder".into(), AgentRole::Recorder);
    recorder.reads = vec![keys::EVERYTHING.into()];
    grants.push(recorder);

    // Replay writes nothing but replayed messages, not even a liveliness token.
    let mut replay = Grant::new("replay".into(), AgentRole::Replay);
    replay.writes = vec![keys::REPLAY_ALL.into()];
    replay.serves.clear();
    grants.push(replay);
    grants
}

/// The router's `access_control` section: default deny, one subject and policy per identity.
pub fn access_control(d: &Deployment) -> Value {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for (i, g) in grants(d).iter().enumerate() {
        let id = format!("g{i}-{}", g.user);
        let grant_rules = g.rules(&id);
        let rule_ids: Vec<Value> = grant_rules.iter().map(|r| r["id"].clone()).collect();
        rules.extend(grant_rules);
        subjects.push(json!({ "id": format!("{id}-subject"), "usernames": [g.user] }));
        policies.push(json!({
            "id": format!("{id}-policy"),
            "rules": rule_ids,
            "subjects": [format!("{id}-subject")],
        }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Every user name of the deployment, in policy order.
pub fn users(d: &Deployment) -> Vec<String> {
    grants(d).into_iter().map(|g| g.user).collect()
}

/// Where a secure router finds its certificate, key and user dictionary, and where it
/// listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RouterFiles {
    /// The TLS endpoint, for example `tls/0.0.0.0:7448`.
    pub listen: String,
    pub certificate: String,
    pub private_key: String,
    /// The user/password dictionary, one `user:password` per line.
    pub dictionary: String,
}

impl Default for RouterFiles {
    /// The test layout: `deploy/tls/make-test-ca.sh` output and the example dictionary.
    fn default() -> Self {
        Self {
            listen: "tls/0.0.0.0:7448".into(),
            certificate: "deploy/tls/out/router.pem".into(),
            private_key: "deploy/tls/out/router.key".into(),
            dictionary: "deploy/zenoh/users.example.txt".into(),
        }
    }
}

/// A complete Zenoh router configuration: TLS only, user/password authentication, and the
/// default-deny access-control policy of `d`.
pub fn router_config(d: &Deployment, files: &RouterFiles) -> Value {
    json!({
        "mode": "router",
        "listen": { "endpoints": [files.listen] },
        "scouting": { "multicast": { "enabled": false } },
        "transport": {
            "link": {
                "tls": {
                    "listen_certificate": files.certificate,
                    "listen_private_key": files.private_key,
                },
                "rx": { "max_message_size": crate::runtime::config::MAX_MESSAGE_SIZE },
            },
            "auth": { "usrpwd": { "dictionary_file": files.dictionary } },
        },
        "access_control": access_control(d),
    })
}

/// The example deployment of `deploy/`: site `site-a` with beds `bed-1` and `bed-2`, and
/// the triage identity `ward-a`.
pub fn example_deployment() -> Result<Deployment, same_schemas::KeyError> {
    Ok(Deployment {
        sites: vec![Site {
            site: SiteId::new("site-a")?,
            beds: vec![BedId::new("bed-1")?, BedId::new("bed-2")?],
        }],
        triage: vec!["ward-a".into()],
    })
}
