//! One small, valid example message of every kind.
//!
//! Used by `same schema --example`, by the documentation and by tests across the workspace
//! (round trips, fuzzing seeds, recorder fixtures). Every example is **synthetic**: made up
//! here, never patient data.

use crate::*;

/// The producer stamped on examples.
pub fn producer() -> Producer {
    Producer {
        name: "same-examples".into(),
        version: env!("CARGO_PKG_VERSION").into(),
    }
}

/// A fixed example route: site `site-a`, bed `bed-1`, session `sess-0001`.
pub fn route() -> Route {
    Route {
        site: SiteId::new("site-a").expect("valid id"),
        bed: BedId::new("bed-1").expect("valid id"),
        session: SessionId::new("sess-0001").expect("valid id"),
    }
}

fn envelope(route: &Route, n: u32) -> Envelope {
    Envelope {
        message_id: MessageId::new(format!("msg-{n:04}")).expect("valid id"),
        route: route.clone(),
        parents: Vec::new(),
        producer: producer(),
        assets: vec![AssetRef {
            kind: AssetKind::Prior,
            name: "ari-prior".into(),
            version: "1".into(),
            sha256: "0".repeat(64),
        }],
        publish_time_ns: 1_765_000_000_000_000_000 + u64::from(n),
        latencies: vec![StageLatency {
            stage: "example".into(),
            duration_ns: 1000,
        }],
    }
}

/// A closed tetrahedron with outward winding and unit vertex normals, in `frame`, centred at
/// `center` (metres), edge about `size` metres.
pub fn tetrahedron(frame: Frame, center: Vec3, size: f32) -> Mesh {
    let s = size / 2.0;
    let c = center.map(|x| x as f32);
    let dirs: [[f32; 3]; 4] = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    let inv = 1.0 / 3.0_f32.sqrt();
    Mesh {
        frame,
        vertices: dirs
            .iter()
            .map(|d| [c[0] + s * d[0], c[1] + s * d[1], c[2] + s * d[2]])
            .collect(),
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        normals: Some(
            dirs.iter()
                .map(|d| [d[0] * inv, d[1] * inv, d[2] * inv])
                .collect(),
        ),
    }
}

fn sender(role: SenderRole) -> Sender {
    Sender {
        role,
        id: AgentId::new("agent-example").expect("valid id"),
    }
}

fn acs() -> Transform {
    Transform {
        parent: Frame::World,
        child: Frame::Body,
        translation: [0.0, 0.0, 1.0],
        rotation: Quaternion::IDENTITY,
    }
}

const I3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
const COV: Mat3 = [[4e-4, 0.0, 0.0], [0.0, 6e-4, 0.0], [0.0, 0.0, 3e-4]];

fn liver() -> OrganKey {
    OrganKey::new("liver").expect("liver is in the vocabulary")
}

fn loc(key: &str) -> LocationKey {
    LocationKey::new(key).expect("valid location key")
}

/// The example message of a kind, on the given route.
pub fn example(kind: MessageKind, route: &Route) -> AnyMessage {
    let env = |n| envelope(route, n);
    match kind {
        MessageKind::Complaint => Complaint {
            schema_version: SCHEMA_VERSION,
            envelope: env(1),
            complaint_id: ComplaintId::new("c-0001").expect("valid id"),
            text: "Pain in the right upper abdomen after fatty meals".into(),
            language: "en".into(),
            sender: sender(SenderRole::Triage),
        }
        .into(),
        MessageKind::Target => GroundedTarget {
            schema_version: SCHEMA_VERSION,
            envelope: env(2),
            complaint_id: ComplaintId::new("c-0001").expect("valid id"),
            complaint_message: MessageId::new("msg-0001").expect("valid id"),
            primary: TargetSpec {
                organ: OrganKey::new("gallbladder").expect("known organ"),
                locations: vec![
                    RankedLocation {
                        location: loc("fundus"),
                        score: 0.6,
                    },
                    RankedLocation {
                        location: LocationKey::WHOLE,
                        score: 0.4,
                    },
                ],
                task: TaskType::Localization,
                confidence: 0.8,
            },
            secondary: vec![TargetSpec {
                organ: liver(),
                locations: vec![RankedLocation {
                    location: loc("gallbladder_fossa"),
                    score: 1.0,
                }],
                task: TaskType::Screening,
                confidence: 0.3,
            }],
            evidence: vec![Evidence {
                unit_id: "u-000001".into(),
                score: 0.71,
                organ: OrganKey::new("gallbladder").expect("known organ"),
                locations: vec![loc("fundus")],
                symptom: "postprandial right upper quadrant pain".into(),
                basis: "biliary colic typically follows fatty meals".into(),
                source: "curated".into(),
            }],
            method: GroundingMethod::Retrieval,
            low_confidence: false,
        }
        .into(),
        MessageKind::Camera => {
            let (w, h) = (4u32, 3u32);
            CameraFrame {
                schema_version: SCHEMA_VERSION,
                envelope: env(3),
                capture_time_ns: 1_765_000_000_000_000_000,
                rgb: ImageData::Raw {
                    encoding: PixelEncoding::Rgb8,
                    width: w,
                    height: h,
                    data: Bytes(vec![128; (w * h * 3) as usize]),
                },
                depth: ImageData::Raw {
                    encoding: PixelEncoding::Depth16Mm,
                    width: w,
                    height: h,
                    data: Bytes([1000u16.to_le_bytes(); 12].concat()),
                },
                intrinsics: Intrinsics {
                    width: w,
                    height: h,
                    fx: 3.0,
                    fy: 3.0,
                    cx: 2.0,
                    cy: 1.5,
                },
                camera_to_robot_base: Some(Transform {
                    parent: Frame::RobotBase,
                    child: Frame::Camera,
                    translation: [0.5, 0.0, 1.2],
                    rotation: Quaternion {
                        x: 1.0,
                        y: 0.0,
                        z: 0.0,
                        w: 0.0,
                    },
                }),
                synthetic: true,
            }
            .into()
        }
        MessageKind::Observation => BodyObservation {
            schema_version: SCHEMA_VERSION,
            envelope: env(4),
            frame: Frame::World,
            source: ObservationSource::Synthetic,
            camera_message: None,
            image_size: Some([640, 480]),
            keypoints_2d: vec![Keypoint2d {
                name: KeypointName::Nose,
                uv: [320.0, 100.0],
                confidence: 0.9,
            }],
            keypoints_3d: vec![
                Keypoint3d {
                    name: KeypointName::LeftHip,
                    position: [0.1, 0.0, 1.0],
                    confidence: 0.9,
                    depth: DepthStatus::Measured,
                },
                Keypoint3d {
                    name: KeypointName::RightHip,
                    position: [-0.1, 0.0, 1.0],
                    confidence: 0.8,
                    depth: DepthStatus::Missing,
                },
            ],
            skin: Some(SkinSurface::Mesh {
                mesh: tetrahedron(Frame::World, [0.0, 0.3, 1.0], 0.3),
            }),
            synthetic: true,
        }
        .into(),
        MessageKind::Body => {
            let joint = |name: &str, parent, head: Vec3, tail: Vec3| RigJoint {
                name: name.into(),
                parent,
                head,
                tail,
                orientation: Quaternion::IDENTITY,
            };
            let rig = |frame| Rig {
                frame,
                joints: vec![
                    joint("root", None, [0.0, 0.0, 0.0], [0.0, 0.1, 0.0]),
                    joint("spine05", Some(0), [0.0, 0.1, 0.0], [0.0, 0.2, 0.0]),
                ],
            };
            BodyState {
                schema_version: SCHEMA_VERSION,
                envelope: env(5),
                observation_message: Some(MessageId::new("msg-0004").expect("valid id")),
                macros: MacroParameters {
                    gender: 1.0,
                    age: 0.5,
                    muscle: 0.5,
                    weight: 0.5,
                    height: 0.5,
                    proportions: 0.5,
                },
                rest_rig: rig(Frame::Body),
                posed_rig: rig(Frame::World),
                skin: tetrahedron(Frame::World, [0.0, 0.3, 1.0], 0.3),
                acs: acs(),
                fit: FitQuality {
                    keypoint_rmse_m: Some(0.008),
                    skin_rmse_m: None,
                    iterations: 12,
                    converged: true,
                },
                synthetic: true,
            }
            .into()
        }
        MessageKind::Anatomy => AnatomyState {
            schema_version: SCHEMA_VERSION,
            envelope: env(6),
            acs: acs(),
            organs: vec![OrganState {
                organ: liver(),
                mesh: Some(tetrahedron(Frame::World, [-0.08, 0.25, 1.02], 0.15)),
                centroid: [-0.08, 0.25, 1.02],
                log_scale: [0.05, -0.02, 0.0],
                rotation: I3,
                sigma_dc: COV,
                sigma2_pos: [2e-4, 3e-4, 1e-4],
                sigma2_scale: [0.01, 0.01, 0.01],
                landmarks: vec![
                    Landmark {
                        location: LocationKey::WHOLE,
                        position: [-0.08, 0.25, 1.02],
                    },
                    Landmark {
                        location: loc("porta_hepatis"),
                        position: [-0.05, 0.22, 1.0],
                    },
                ],
                prior_real_subjects: 4,
                single_subject_prior: false,
            }],
            bones: vec![BoneState {
                bone: "rib_cage".into(),
                mesh: tetrahedron(Frame::World, [0.0, 0.3, 1.0], 0.25),
            }],
            synthetic: true,
        }
        .into(),
        MessageKind::ProbeInit => {
            let candidate = |rank, s_align: f64| Candidate {
                rank,
                contact: [-0.08, 0.25, 1.13],
                normal: [0.0, 0.0, 1.0],
                ray: [0.0, 0.0, -1.0],
                pose: Pose {
                    position: [-0.08, 0.25, 1.13],
                    orientation: Quaternion {
                        x: 1.0,
                        y: 0.0,
                        z: 0.0,
                        w: 0.0,
                    },
                },
                pose_robot_base: None,
                tilt_rad: 0.0,
                s_align,
                s_skel: 1.0,
                score: s_align,
                access: AccessRoute::Subcostal,
                view: ViewPlane::Oblique,
            };
            ProbeInitialization {
                schema_version: SCHEMA_VERSION,
                envelope: env(7),
                organ: liver(),
                task: TaskType::Localization,
                targets: vec![TargetInit {
                    location: loc("porta_hepatis"),
                    requested: None,
                    p_tar: [-0.05, 0.22, 1.0],
                    candidates: vec![candidate(1, 1.0), candidate(2, 0.9)],
                    search_region: Some(SearchRegion {
                        center: [-0.08, 0.25, 1.13],
                        normal: [0.0, 0.0, 1.0],
                        major_axis: [0.0, 1.0, 0.0],
                        semi_axes_m: [0.04, 0.03],
                        confidence: 0.95,
                        covariance: COV,
                        population_covariance: COV,
                    }),
                    flags: TargetFlags::default(),
                }],
                tcp_offset_m: Some(0.12),
                synthetic: true,
            }
            .into()
        }
        MessageKind::Command => Command {
            schema_version: SCHEMA_VERSION,
            envelope: env(8),
            action: CommandAction::NextCandidate,
            refers_to: Some(MessageId::new("msg-0007").expect("valid id")),
            issuer: sender(SenderRole::Robot),
            reason: Some("contact lost".into()),
        }
        .into(),
        MessageKind::Outcome => Outcome {
            schema_version: SCHEMA_VERSION,
            envelope: env(9),
            probe_init_message: MessageId::new("msg-0007").expect("valid id"),
            organ: liver(),
            location: loc("porta_hepatis"),
            candidate_rank: 1,
            executed_pose: FramedPose {
                frame: Frame::World,
                pose: Pose {
                    position: [-0.08, 0.25, 1.13],
                    orientation: Quaternion::IDENTITY,
                },
            },
            contact_force_n: Some(4.5),
            verdict: ViewVerdict {
                organ_seen: true,
                anatomy_match: Some(true),
                image_quality: ImageQuality::Good,
            },
            verdict_source: VerdictSource::Scripted,
            ultrasound_frame: None,
        }
        .into(),
        MessageKind::Status => AgentStatus {
            schema_version: SCHEMA_VERSION,
            envelope: env(10),
            role: AgentRole::Edge,
            agent_id: AgentId::new("edge-site-a-bed-1").expect("valid id"),
            state: AgentState::Ready,
            queue_depth: 0,
            queue_capacity: 16,
            recorder_present: Some(true),
            cloud_present: None,
            warnings: Vec::new(),
            rejected: 3,
            suppressed_reports: 1,
            uptime_s: 12.5,
        }
        .into(),
        MessageKind::Error => ErrorReport {
            schema_version: SCHEMA_VERSION,
            envelope: env(11),
            cause: ErrorCause::Invalid,
            key: Some("same/v1/site-a/bed-1/sess-0001/observation".into()),
            message_id: Some(MessageId::new("msg-0004").expect("valid id")),
            field: Some("keypoints_3d[0].position[2]".into()),
            stage: None,
            text: "field `keypoints_3d[0].position[2]`: value is not finite".into(),
            suppressed: 1,
        }
        .into(),
    }
}

/// Every kind's example, in pipeline order.
pub fn all(route: &Route) -> Vec<AnyMessage> {
    MessageKind::ALL
        .iter()
        .map(|&k| example(k, route))
        .collect()
}
