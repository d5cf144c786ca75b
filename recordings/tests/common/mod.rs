//! Test fixtures: one small valid message of every kind, and recording metadata.
#![allow(dead_code)]

use std::collections::BTreeMap;

use same_recordings::RecordingMetadata;
use same_schemas::*;

pub const SITE: &str = "site1";
pub const BED: &str = "bed2";

pub fn session(s: &str) -> SessionId {
    SessionId::new(s).expect("valid session id")
}

pub fn key(session_id: &str, kind: MessageKind) -> MessageKey {
    MessageKey::new(
        SiteId::new(SITE).expect("site"),
        BedId::new(BED).expect("bed"),
        session(session_id),
        kind,
    )
}

pub fn route(session_id: &str) -> Route {
    Route {
        site: SiteId::new(SITE).expect("site"),
        bed: BedId::new(BED).expect("bed"),
        session: session(session_id),
    }
}

/// A fixed envelope: message id `m<n>`, published at `publish_ns`.
pub fn envelope(session_id: &str, n: u64, publish_ns: u64) -> Envelope {
    Envelope {
        message_id: MessageId::new(format!("m{n}")).expect("message id"),
        route: route(session_id),
        parents: Vec::new(),
        producer: Producer {
            name: "same-test".into(),
            version: "0.1.0".into(),
        },
        assets: Vec::new(),
        publish_time_ns: publish_ns,
        latencies: vec![StageLatency {
            stage: "ari".into(),
            duration_ns: 1_000,
        }],
    }
}

pub fn metadata() -> RecordingMetadata {
    RecordingMetadata {
        same_version: "0.1.0".into(),
        host: "edge-host-7".into(),
        assets: vec![AssetRef {
            kind: AssetKind::Prior,
            name: "ari-prior".into(),
            version: "2".into(),
            sha256: "0123456789abcdef".repeat(4),
        }],
        config: BTreeMap::from([("recorder.max_file_bytes".to_owned(), "1048576".to_owned())]),
    }
}

fn organ(k: &str) -> OrganKey {
    OrganKey::new(k).expect("organ key")
}

fn location(k: &str) -> LocationKey {
    LocationKey::new(k).expect("location key")
}

fn agent() -> AgentId {
    AgentId::new("agent-1").expect("agent id")
}

/// A closed tetrahedron in `world` centred at `at`, edge about `scale` metres.
pub fn tetra(at: [f32; 3], scale: f32) -> Mesh {
    examples::tetrahedron(Frame::World, at.map(f64::from), scale)
}

/// One message of `kind` for `session_id`, numbered `n`, published at `publish_ns`: the
/// schemas' example of the kind with this envelope.
pub fn message(kind: MessageKind, session_id: &str, n: u64, publish_ns: u64) -> AnyMessage {
    let mut m = examples::example(kind, &route(session_id));
    *m.envelope_mut() = envelope(session_id, n, publish_ns);
    m
}

macro_rules! fixture {
    ($($name:ident: $kind:ident => $ty:ident),* $(,)?) => {$(
        /// The example message of its kind with the envelope `e`.
        pub fn $name(e: Envelope) -> $ty {
            let session = e.route.session.to_string();
            let mut m = examples::example(MessageKind::$kind, &route(&session));
            *m.envelope_mut() = e;
            match m {
                AnyMessage::$kind(m) => *m,
                _ => unreachable!("example of the requested kind"),
            }
        }
    )*};
}

fixture! {
    anatomy: Anatomy => AnatomyState,
    probe_init: ProbeInit => ProbeInitialization,
    command: Command => Command,
    status: Status => AgentStatus,
}

/// A small deterministic generator (SplitMix64) for seeded test inputs.
#[derive(Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `lo..hi` (`hi > lo`).
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi - lo)
    }
}
