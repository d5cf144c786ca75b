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

/// A tetrahedron with `scale` metres edges around `at`, in `world`.
pub fn tetra(at: [f32; 3], scale: f32) -> Mesh {
    let v = |x: f32, y: f32, z: f32| [at[0] + x * scale, at[1] + y * scale, at[2] + z * scale];
    Mesh {
        frame: Frame::World,
        vertices: vec![
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, 1.0, 0.0),
            v(0.0, 0.0, 1.0),
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        normals: None,
    }
}

fn acs() -> Transform {
    Transform {
        parent: Frame::World,
        child: Frame::Body,
        translation: [0.0, 0.0, 0.9],
        rotation: Quaternion::IDENTITY,
    }
}

fn diag(x: f64) -> Mat3 {
    [[x, 0.0, 0.0], [0.0, x, 0.0], [0.0, 0.0, x]]
}

pub fn complaint(e: Envelope) -> Complaint {
    Complaint {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        complaint_id: ComplaintId::new("c1").expect("complaint id"),
        text: "pain in the upper right abdomen".into(),
        language: "en".into(),
        sender: Sender {
            role: SenderRole::Triage,
            id: agent(),
        },
    }
}

pub fn target(e: Envelope) -> GroundedTarget {
    GroundedTarget {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        complaint_id: ComplaintId::new("c1").expect("complaint id"),
        complaint_message: MessageId::new("m0").expect("id"),
        primary: TargetSpec {
            organ: organ("liver"),
            locations: vec![RankedLocation {
                location: location("whole"),
                score: 0.9,
            }],
            task: TaskType::Localization,
            confidence: 0.8,
        },
        secondary: Vec::new(),
        evidence: Vec::new(),
        method: GroundingMethod::Retrieval,
        low_confidence: false,
    }
}

pub fn camera(e: Envelope) -> CameraFrame {
    CameraFrame {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        capture_time_ns: 1_000,
        rgb: ImageData::Raw {
            encoding: PixelEncoding::Rgb8,
            width: 2,
            height: 2,
            data: Bytes(vec![7; 12]),
        },
        depth: ImageData::Raw {
            encoding: PixelEncoding::Depth16Mm,
            width: 2,
            height: 2,
            data: Bytes(vec![1; 8]),
        },
        intrinsics: Intrinsics {
            width: 2,
            height: 2,
            fx: 1.0,
            fy: 1.0,
            cx: 1.0,
            cy: 1.0,
        },
        camera_to_robot_base: None,
        synthetic: true,
    }
}

pub fn observation(e: Envelope) -> BodyObservation {
    BodyObservation {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        frame: Frame::Camera,
        source: ObservationSource::Synthetic,
        camera_message: None,
        image_size: None,
        keypoints_2d: Vec::new(),
        keypoints_3d: vec![Keypoint3d {
            name: KeypointName::Nose,
            position: [0.0, 0.0, 1.0],
            confidence: 0.9,
            depth: DepthStatus::Measured,
        }],
        skin: None,
        synthetic: true,
    }
}

fn rig(frame: Frame) -> Rig {
    Rig {
        frame,
        joints: vec![RigJoint {
            name: "root".into(),
            parent: None,
            head: [0.0, 0.0, 0.0],
            tail: [0.0, 0.1, 0.0],
            orientation: Quaternion::IDENTITY,
        }],
    }
}

pub fn body(e: Envelope) -> BodyState {
    BodyState {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        observation_message: None,
        macros: MacroParameters {
            gender: 0.5,
            age: 0.5,
            muscle: 0.5,
            weight: 0.5,
            height: 0.5,
            proportions: 0.5,
        },
        rest_rig: rig(Frame::Body),
        posed_rig: rig(Frame::World),
        skin: tetra([0.0, 0.0, 0.8], 0.5),
        acs: acs(),
        fit: FitQuality {
            keypoint_rmse_m: Some(0.01),
            skin_rmse_m: None,
            iterations: 10,
            converged: true,
        },
        synthetic: true,
    }
}

pub fn anatomy(e: Envelope) -> AnatomyState {
    let organ_state = |key: &str, at: [f32; 3], mesh: bool| OrganState {
        organ: organ(key),
        mesh: mesh.then(|| tetra(at, 0.05)),
        centroid: at.map(f64::from),
        log_scale: [0.0; 3],
        rotation: diag(1.0),
        sigma_dc: diag(1e-4),
        sigma2_pos: [1e-5; 3],
        sigma2_scale: [1e-3; 3],
        landmarks: Vec::new(),
        prior_real_subjects: 5,
        single_subject_prior: false,
    };
    AnatomyState {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        acs: acs(),
        organs: vec![
            organ_state("liver", [-0.08, 0.05, 0.95], true),
            organ_state("gallbladder", [-0.05, 0.02, 0.97], false),
        ],
        bones: vec![BoneState {
            bone: "sternum".into(),
            mesh: tetra([0.0, 0.1, 1.0], 0.03),
        }],
        synthetic: true,
    }
}

/// The probe axis (+z) pointing down world -z: a half turn about x.
pub const PROBE_DOWN: Quaternion = Quaternion {
    x: 1.0,
    y: 0.0,
    z: 0.0,
    w: 0.0,
};

pub fn probe_init(e: Envelope) -> ProbeInitialization {
    let candidate = |rank: u32, x: f64, s_align: f64| Candidate {
        rank,
        contact: [x, 0.05, 1.05],
        normal: [0.0, 0.0, 1.0],
        ray: [0.0, 0.0, -1.0],
        pose: Pose {
            position: [x, 0.05, 1.05],
            orientation: PROBE_DOWN,
        },
        pose_robot_base: None,
        tilt_rad: 0.0,
        s_align,
        s_skel: 1.0,
        score: s_align,
        access: AccessRoute::Anterior,
        view: ViewPlane::Sagittal,
    };
    ProbeInitialization {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        organ: organ("liver"),
        task: TaskType::Localization,
        targets: vec![TargetInit {
            location: location("whole"),
            requested: None,
            p_tar: [-0.08, 0.05, 0.95],
            candidates: vec![candidate(1, -0.08, 1.0), candidate(2, -0.06, 0.9)],
            search_region: Some(SearchRegion {
                center: [-0.08, 0.05, 1.05],
                normal: [0.0, 0.0, 1.0],
                major_axis: [0.0, 1.0, 0.0],
                semi_axes_m: [0.03, 0.015],
                confidence: 0.95,
                covariance: diag(1e-5),
                population_covariance: diag(1e-4),
            }),
            flags: TargetFlags::default(),
        }],
        tcp_offset_m: None,
        synthetic: true,
    }
}

pub fn command(e: Envelope) -> Command {
    Command {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        action: CommandAction::Acknowledge,
        refers_to: None,
        issuer: Sender {
            role: SenderRole::Operator,
            id: agent(),
        },
        reason: None,
    }
}

pub fn outcome(e: Envelope) -> Outcome {
    Outcome {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        probe_init_message: MessageId::new("m6").expect("id"),
        organ: organ("liver"),
        location: location("whole"),
        candidate_rank: 1,
        executed_pose: FramedPose {
            frame: Frame::World,
            pose: Pose {
                position: [-0.08, 0.05, 1.05],
                orientation: PROBE_DOWN,
            },
        },
        contact_force_n: Some(5.0),
        verdict: ViewVerdict {
            organ_seen: true,
            anatomy_match: Some(true),
            image_quality: ImageQuality::Good,
        },
        verdict_source: VerdictSource::Scripted,
        ultrasound_frame: None,
    }
}

pub fn status(e: Envelope) -> AgentStatus {
    AgentStatus {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        role: AgentRole::Edge,
        agent_id: agent(),
        state: AgentState::Ready,
        queue_depth: 0,
        queue_capacity: 8,
        recorder_present: Some(true),
        warnings: Vec::new(),
        uptime_s: 12.5,
    }
}

pub fn error_report(e: Envelope) -> ErrorReport {
    ErrorReport {
        schema_version: SCHEMA_VERSION,
        envelope: e,
        cause: ErrorCause::Malformed,
        key: Some("same/v1/site1/bed2/s1/target".into()),
        message_id: None,
        field: Some("primary.organ".into()),
        stage: None,
        text: "unknown organ".into(),
    }
}

/// One message of `kind` for `session_id`, numbered `n`, published at `publish_ns`.
pub fn message(kind: MessageKind, session_id: &str, n: u64, publish_ns: u64) -> AnyMessage {
    let e = envelope(session_id, n, publish_ns);
    match kind {
        MessageKind::Complaint => complaint(e).into(),
        MessageKind::Target => target(e).into(),
        MessageKind::Camera => camera(e).into(),
        MessageKind::Observation => observation(e).into(),
        MessageKind::Body => body(e).into(),
        MessageKind::Anatomy => anatomy(e).into(),
        MessageKind::ProbeInit => probe_init(e).into(),
        MessageKind::Command => command(e).into(),
        MessageKind::Outcome => outcome(e).into(),
        MessageKind::Status => status(e).into(),
        MessageKind::Error => error_report(e).into(),
    }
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
