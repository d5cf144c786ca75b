//! `same demo`: the whole chain in one process on an embedded Zenoh peer — a scripted triage
//! with three complaints, the cloud agent (CSG), the edge agent (body fit, ARI, ATI), a
//! scripted robot that reports outcomes, and the recorder writing MCAP.
//!
//! The body observation is **synthetic**: an RGB-D frame of the committed body model, supine
//! under a ceiling camera, rendered by `same_edge::synth` ([`synthetic_observation`]). Every
//! message says so.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use same_cloud::ground::Grounder;
use same_edge::body::BodyModel;
use same_edge::synth::{SceneOptions, Sex, SubjectSpec, render, shape_subject};
use same_recordings::RecorderKey;
use same_schemas::{
    AgentId, AnyMessage, AssetRef, BodyObservation, Complaint, ComplaintId, Envelope, KeyFilter,
    MessageKind, Outcome, ProbeInitialization, Route, SCHEMA_VERSION, Sender, SenderRole,
    VerdictSource,
};

use crate::cloud_agent::CloudAgent;
use crate::edge_agent::{EdgeAgent, EdgeConfig};
use crate::edge_stages::EdgeStages;
use crate::recorder::{self, RecorderConfig, RecorderReport};
use crate::robot::{self, RobotPolicy, VerdictRule};
use crate::runtime::Bus;
use crate::{cloud_agent, edge_agent};

/// The scripted triage's complaints: a liver case, a right-kidney case and an ambiguous one.
pub const COMPLAINTS: [&str; 3] = [
    "Dull ache under the right ribs and a swollen abdomen; the liver feels enlarged",
    "Sharp right flank pain spreading to the groin, with blood in the urine",
    "I have felt tired and unwell for weeks with some discomfort in my tummy",
];

/// The demo's **synthetic** body observation: one frame rendered by [`same_edge::synth`]
/// from the committed body model ([`DEMO_SUBJECT`], supine under the ceiling camera of
/// [`SceneOptions::default`], seed 0), as the camera front end delivers it: keypoints
/// back-projected from the rendered depth and the organized skin cloud, in `camera`, metres.
pub fn synthetic_observation(
    model: &BodyModel,
    envelope: Envelope,
) -> anyhow::Result<BodyObservation> {
    let (sex, height_m, bmi) = DEMO_SUBJECT;
    let subject = shape_subject(model, &SubjectSpec::new(sex, height_m, bmi))?;
    let frame = render(model, &subject, &SceneOptions::default())?;
    Ok(frame.to_observation(envelope))
}

/// The demo's synthetic subject: sex, stature (m) and BMI (kg/m²).
pub const DEMO_SUBJECT: (Sex, f64, f64) = (Sex::Female, 1.65, 23.0);

/// The scripted robot's outcome for a probe initialization: the robot policy's choice, with
/// the scripted `s_align` verdict ([`VerdictRule::Alignment`]). Synthetic.
pub fn scripted_outcome(bus: &Bus, probe: &ProbeInitialization) -> Option<Outcome> {
    let mut policy = RobotPolicy::new(Duration::from_secs(3600), None);
    let choice = policy.choose(probe, same_schemas::now_ns()).ok()?;
    let verdict = robot::scripted_verdict(VerdictRule::Alignment, &choice)?;
    Some(robot::outcome(
        bus,
        probe,
        &choice,
        verdict,
        VerdictSource::Scripted,
    ))
}

/// What the demo ran and wrote.
#[derive(Debug)]
pub struct DemoReport {
    /// Every message seen on the bus, in arrival order.
    pub messages: Vec<AnyMessage>,
    pub recording: RecorderReport,
}

/// The directory of the demo's signing key, `~/.cache/same/keys/demo`: made with its key
/// on the first `same demo`.
pub fn demo_key_dir() -> PathBuf {
    same_schemas::local::cache_dir().join("keys").join("demo")
}

/// Runs the demo on `bus` for `complaints`, recording into `out_dir`, each file signed with
/// `signing_key` when given.
pub async fn run(
    bus: &Bus,
    grounder: Grounder,
    db_assets: Vec<AssetRef>,
    complaints: &[&str],
    out_dir: PathBuf,
    timeout: Duration,
    signing_key: Option<RecorderKey>,
) -> anyhow::Result<DemoReport> {
    let route = Route {
        site: "demo-site".parse()?,
        bed: "bed-1".parse()?,
        session: format!("demo-{}", same_schemas::now_ns() / 1_000_000_000).parse()?,
    };
    let (stop_tx, _) = tokio::sync::broadcast::channel::<()>(1);
    let stop = |tx: &tokio::sync::broadcast::Sender<()>| {
        let mut rx = tx.subscribe();
        async move {
            let _ = rx.recv().await;
        }
    };
    let monitor = bus.subscribe::<AnyMessage>(&KeyFilter::all()).await?;
    let recorder_config = RecorderConfig {
        keyexpr: KeyFilter::all().to_string(),
        out_dir,
        prefix: "demo".into(),
        max_file_bytes: 512 * 1024 * 1024,
        idle_close: recorder::IDLE_CLOSE,
        scenes: true,
        agent: AgentId::new("demo-recorder")?,
        signing_key,
    };
    let rec_bus = bus.clone();
    let rec_stop = stop(&stop_tx);
    let recording =
        tokio::spawn(async move { recorder::run(&rec_bus, &recorder_config, rec_stop).await });
    let stages = Arc::new(EdgeStages::committed()?);
    let (cloud_ready, cloud_up) = tokio::sync::oneshot::channel::<()>();
    let (edge_ready, edge_up) = tokio::sync::oneshot::channel::<()>();
    let cloud_spec = CloudAgent::new(
        bus.clone(),
        Arc::new(grounder),
        db_assets,
        AgentId::new("demo-cloud")?,
    );
    let edge_spec = EdgeAgent::new(
        bus.clone(),
        stages.clone(),
        route.site.clone(),
        route.bed.clone(),
        AgentId::new("demo-edge")?,
        EdgeConfig::default(),
    )
    .await?;
    let cloud = tokio::spawn(cloud_agent::run(
        cloud_spec,
        move || {
            let _ = cloud_ready.send(());
        },
        stop(&stop_tx),
    ));
    let edge = tokio::spawn(edge_agent::run(
        edge_spec,
        move || {
            let _ = edge_ready.send(());
        },
        stop(&stop_tx),
    ));
    // Publish only once both agents are subscribed (and the recorder has had a moment).
    cloud_up
        .await
        .map_err(|_| anyhow::anyhow!("the cloud agent stopped before it was ready"))?;
    edge_up
        .await
        .map_err(|_| anyhow::anyhow!("the edge agent stopped before it was ready"))?;
    tokio::time::sleep(Duration::from_millis(200)).await;

    let model = BodyModel::committed()?;
    let observation = synthetic_observation(&model, bus.envelope(route.clone(), []))?;
    bus.publish(&observation).await?;
    for (i, text) in complaints.iter().enumerate() {
        let complaint = Complaint {
            schema_version: SCHEMA_VERSION,
            envelope: bus.envelope(route.clone(), []),
            complaint_id: ComplaintId::new(format!("demo-{}", i + 1))?,
            text: (*text).to_owned(),
            language: "en".into(),
            sender: Sender {
                role: SenderRole::Triage,
                id: AgentId::new("demo-triage")?,
            },
        };
        bus.publish(&complaint).await?;
    }

    // The scripted robot, inline: answer each probe initialization with an outcome, until
    // every complaint has a probe initialization or an error.
    let mut messages = Vec::new();
    let mut answered = 0;
    let deadline = tokio::time::Instant::now() + timeout;
    while answered < complaints.len() {
        let Ok(Some(r)) = tokio::time::timeout_at(deadline, monitor.recv()).await else {
            anyhow::bail!(
                "timed out: {answered} of {} complaints answered",
                complaints.len()
            );
        };
        match &r.message {
            AnyMessage::ProbeInit(p) => {
                answered += 1;
                if let Some(outcome) = scripted_outcome(bus, p) {
                    bus.publish(&outcome).await?;
                }
            }
            AnyMessage::Error(e) if e.stage.is_some() => answered += 1,
            _ => {}
        }
        messages.push(r.message);
    }
    // Let the last outcomes reach the recorder, then stop every agent.
    while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(500), monitor.recv()).await {
        messages.push(r.message);
    }
    let _ = stop_tx.send(());
    cloud.await??;
    edge.await??;
    let recording = recording.await??;
    Ok(DemoReport {
        messages,
        recording,
    })
}

/// A readable summary of a demo run, one block per complaint: the grounded target with its
/// evidence, then what the edge and the robot did with it.
pub fn summary(report: &DemoReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let ms = |e: &Envelope| {
        e.latencies
            .iter()
            .map(|l| format!("{} {:.1} ms", l.stage, l.duration_ns as f64 / 1e6))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let round = |p: [f64; 3]| p.map(|x| (x * 1000.0).round() / 1000.0);
    fn children<'a>(
        messages: &'a [AnyMessage],
        id: &'a same_schemas::MessageId,
    ) -> impl Iterator<Item = &'a AnyMessage> + 'a {
        messages
            .iter()
            .filter(move |m| m.envelope().parents.contains(id))
    }
    for m in &report.messages {
        let AnyMessage::Target(t) = m else { continue };
        let text = report
            .messages
            .iter()
            .find_map(|m| match m {
                AnyMessage::Complaint(c) if c.envelope.message_id == t.complaint_message => {
                    Some(c.text.as_str())
                }
                _ => None,
            })
            .unwrap_or_default();
        let _ = writeln!(s, "\ncomplaint {}: \"{text}\"", t.complaint_id);
        let locations: Vec<String> = t
            .primary
            .locations
            .iter()
            .map(|l| format!("{} {:.2}", l.location, l.score))
            .collect();
        let _ = writeln!(
            s,
            "  CSG: {} ({}) confidence {:.2}{}; locations {}; {}",
            t.primary.organ,
            t.primary.task.as_str(),
            t.primary.confidence,
            if t.low_confidence {
                " (low confidence)"
            } else {
                ""
            },
            locations.join(", "),
            ms(&t.envelope)
        );
        for sec in &t.secondary {
            let _ = writeln!(
                s,
                "    secondary {} confidence {:.2}",
                sec.organ, sec.confidence
            );
        }
        for e in t.evidence.iter().take(3) {
            let _ = writeln!(
                s,
                "    evidence {} {:.3} [{}] {}: {}",
                e.unit_id, e.score, e.source, e.organ, e.symptom
            );
        }
        for child in children(&report.messages, &t.envelope.message_id) {
            match child {
                AnyMessage::Body(b) => {
                    let _ = writeln!(s, "  body fit (synthetic): {}", ms(&b.envelope));
                }
                AnyMessage::Anatomy(a) => {
                    let organs: Vec<&str> = a.organs.iter().map(|o| o.organ.as_str()).collect();
                    let _ = writeln!(s, "  ARI: {} organs: {}", organs.len(), organs.join(", "));
                }
                AnyMessage::ProbeInit(p) => {
                    let _ = writeln!(s, "  ATI {}: {}", p.organ, ms(&p.envelope));
                    for target in &p.targets {
                        let fallback = if target.flags.fallback_to_centroid {
                            format!(
                                " (requested {}, fell back to the centroid)",
                                target.requested.as_deref().unwrap_or("?")
                            )
                        } else {
                            String::new()
                        };
                        let _ = writeln!(
                            s,
                            "    target {} at {:?} m{fallback}",
                            target.location,
                            round(target.p_tar)
                        );
                        for c in &target.candidates {
                            let _ = writeln!(
                                s,
                                "      #{} contact {:?} s_align {:.3} s_skel {:.3} score {:.3} {:?} {:?}",
                                c.rank,
                                round(c.contact),
                                c.s_align,
                                c.s_skel,
                                c.score,
                                c.access,
                                c.view
                            );
                        }
                    }
                    for o in children(&report.messages, &p.envelope.message_id) {
                        if let AnyMessage::Outcome(o) = o {
                            let _ = writeln!(
                                s,
                                "  robot (scripted): executed {} candidate #{}, organ seen: {}",
                                o.location, o.candidate_rank, o.verdict.organ_seen
                            );
                        }
                    }
                }
                AnyMessage::Error(e) => {
                    let _ = writeln!(
                        s,
                        "  refused by {}: {}",
                        e.stage.as_deref().unwrap_or("the edge"),
                        e.text
                    );
                }
                _ => {}
            }
        }
    }
    let files: Vec<String> = report
        .recording
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    let _ = writeln!(
        s,
        "\nrecorded {} messages ({} undecoded) to {}",
        report.recording.messages,
        report.recording.undecoded,
        files.join(", ")
    );
    let _ = writeln!(
        s,
        "All data in this run are synthetic (a rendered body model, scripted triage and robot)."
    );
    s
}

/// The kinds of message a complete demo session holds.
pub const SESSION_KINDS: [MessageKind; 6] = [
    MessageKind::Observation,
    MessageKind::Complaint,
    MessageKind::Target,
    MessageKind::Body,
    MessageKind::Anatomy,
    MessageKind::ProbeInit,
];
