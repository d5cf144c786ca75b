//! The edge agent of one bed: it keeps the latest observation of each session and, when a
//! target arrives (or an observation for a pending target), runs the edge stages and
//! publishes the body, the anatomy and the probe initialization.
//!
//! Observations come ready-made, or from camera frames: `CameraFrame` messages on a session's
//! key, and a ROS 2 camera's topics through `zenoh-bridge-ros2dds` ([`crate::edge_camera`]).
//! A frame's observation is published (so it is recorded) and then used like any other.
//!
//! Outputs go out through advanced publishers with a history cache and are also kept in a
//! store served on the bed's queryable (`same/v1/<site>/<bed>/**`), so a robot that starts
//! late or restarts gets the latest state either way. Stale observations are refused with a
//! `stale` `ErrorReport`; commands cancel a session, move to the next candidate, or drop the
//! pending target ahead of a re-grounding.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Duration;

use same_schemas::{
    AgentId, AgentRole, AnatomyState, BedId, BodyObservation, BodyState, CameraFrame, Command,
    CommandAction, ErrorCause, GroundedTarget, KeyFilter, Message, MessageKind,
    ProbeInitialization, Route, SessionId, SiteId,
};

use crate::edge_camera::{CameraFront, RosCameraAssembler, RosCameraKeys, RosPart};
use crate::edge_stages::EdgeStages;
use crate::runtime::liveliness::Presence;
use crate::runtime::{Bus, HistoryPublishers, LatestStore, StatusBoard, queryable};

/// The edge agent's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeConfig {
    /// An observation older than this when its target arrives is stale.
    pub max_observation_age: Duration,
    /// Recent sessions whose outputs (history, queryable store) and state are kept.
    pub sessions: usize,
}

impl Default for EdgeConfig {
    /// 120 s observation age, 64 recent sessions.
    fn default() -> Self {
        Self {
            max_observation_age: Duration::from_secs(120),
            sessions: 64,
        }
    }
}

/// The agent's outputs: history publishers for late subscribers, and the queryable store.
struct Outputs {
    bodies: HistoryPublishers<BodyState>,
    anatomy: HistoryPublishers<AnatomyState>,
    probes: HistoryPublishers<ProbeInitialization>,
    latest: LatestStore,
}

impl Outputs {
    fn new(bus: &Bus, sessions: usize) -> Self {
        Self {
            bodies: HistoryPublishers::new(bus.clone(), sessions),
            anatomy: HistoryPublishers::new(bus.clone(), sessions),
            probes: HistoryPublishers::new(bus.clone(), sessions),
            // Three kinds per session.
            latest: LatestStore::new(3 * sessions),
        }
    }

    /// Publishes the body, the anatomy and the probe initialization, in that order.
    async fn publish_all(&self, out: &crate::edge_stages::EdgeOutputs) -> anyhow::Result<()> {
        self.publish(&self.bodies, &out.body).await?;
        self.publish(&self.anatomy, &out.anatomy).await?;
        self.publish(&self.probes, &out.probe).await
    }

    async fn publish<M: Message>(
        &self,
        publishers: &HistoryPublishers<M>,
        message: &M,
    ) -> anyhow::Result<()> {
        let key = publishers.publish(message).await?;
        self.latest.insert(&key, message);
        Ok(())
    }
}

/// What the agent holds per session.
#[derive(Default)]
struct Sessions {
    observations: BTreeMap<SessionId, BodyObservation>,
    pending: BTreeMap<SessionId, GroundedTarget>,
    /// The last probe initialization and how many of its leading candidates were skipped.
    probes: BTreeMap<SessionId, (ProbeInitialization, usize)>,
    cancelled: BTreeSet<SessionId>,
    seen: Vec<SessionId>,
}

impl Sessions {
    /// Keeps `observation` as the session's latest unless a newer one (by publish time) is
    /// kept already: a publisher's history can deliver an older observation after a live one.
    fn observe(&mut self, session: &SessionId, observation: BodyObservation) {
        let newer = self.observations.get(session).is_none_or(|kept| {
            kept.envelope.publish_time_ns <= observation.envelope.publish_time_ns
        });
        if newer {
            self.observations.insert(session.clone(), observation);
        }
    }

    /// Notes that `session` is active; forgets the oldest sessions beyond `capacity`.
    fn touch(&mut self, session: &SessionId, capacity: usize) -> bool {
        let new = !self.seen.contains(session);
        if new {
            self.seen.push(session.clone());
        }
        while self.seen.len() > capacity.max(1) {
            let old = self.seen.remove(0);
            self.observations.remove(&old);
            self.pending.remove(&old);
            self.probes.remove(&old);
            self.cancelled.remove(&old);
        }
        new
    }
}

/// The probe initialization after `skipped` more candidates: every target keeps the
/// candidates after its first `skipped`, ranked again from 1. `None` once none is left.
fn next_candidates(
    bus: &Bus,
    probe: &ProbeInitialization,
    skipped: usize,
    command: &Command,
) -> Option<ProbeInitialization> {
    let mut next = probe.clone();
    for target in &mut next.targets {
        target.candidates = target.candidates.iter().skip(skipped).cloned().collect();
        for (i, c) in target.candidates.iter_mut().enumerate() {
            c.rank = u32::try_from(i + 1).unwrap_or(u32::MAX);
        }
    }
    if next.targets.iter().all(|t| t.candidates.is_empty()) {
        return None;
    }
    next.envelope = bus
        .envelope(
            probe.envelope.route.clone(),
            [
                probe.envelope.message_id.clone(),
                command.envelope.message_id.clone(),
            ],
        )
        .with_assets(probe.envelope.assets.iter().cloned());
    next.envelope
        .latencies
        .clone_from(&probe.envelope.latencies);
    Some(next)
}

/// The edge agent of one bed, ready to run.
#[derive(Debug)]
pub struct EdgeAgent {
    pub bus: Bus,
    pub stages: Arc<EdgeStages>,
    pub site: SiteId,
    pub bed: BedId,
    pub config: EdgeConfig,
    /// Its status (with the recorders' and cloud agents' presence), served on its status
    /// queryable.
    pub board: StatusBoard,
    /// Camera frames to observations (without models, frames are refused).
    pub camera: CameraFront,
    /// The bed's ROS 2 camera topics, if it has one.
    pub ros_camera: Option<RosCameraKeys>,
}

impl EdgeAgent {
    /// The agent `agent` of bed `site`/`bed`, with default limits. It watches the liveliness
    /// of the recorders and of the cloud agents, so that its status and its log warn when
    /// sessions are not recorded or complaints not grounded.
    pub async fn new(
        bus: Bus,
        stages: Arc<EdgeStages>,
        site: SiteId,
        bed: BedId,
        agent: AgentId,
        config: EdgeConfig,
    ) -> anyhow::Result<Self> {
        let board = StatusBoard::new(AgentRole::Edge, agent, stages.assets().to_vec(), 1)
            .watching(Presence::watch(bus.session(), AgentRole::Recorder).await?)
            .watching(Presence::watch(bus.session(), AgentRole::Cloud).await?);
        Ok(Self {
            bus,
            stages,
            site,
            bed,
            config,
            board,
            camera: CameraFront::default(),
            ros_camera: None,
        })
    }

    /// The same agent, turning camera frames into observations with `camera`, and listening
    /// to the ROS 2 camera topics `ros_camera`.
    #[must_use]
    pub fn with_camera(mut self, camera: CameraFront, ros_camera: Option<RosCameraKeys>) -> Self {
        self.camera = camera;
        self.ros_camera = ros_camera;
        self
    }
}

/// Serves the agent's bed until `stop` resolves; `ready` is called once it is subscribed.
pub async fn run(
    agent: EdgeAgent,
    ready: impl FnOnce(),
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let EdgeAgent {
        bus,
        stages,
        site,
        bed,
        config,
        board,
        camera,
        ros_camera,
    } = agent;
    let bed_filter = KeyFilter::bed(site.clone(), bed.clone());
    let observations = bus
        .subscribe_with_history::<BodyObservation>(
            &bed_filter.clone().of_kind(MessageKind::Observation),
        )
        .await?;
    let targets = bus
        .subscribe_with_history::<GroundedTarget>(&bed_filter.clone().of_kind(MessageKind::Target))
        .await?;
    let commands = bus
        .subscribe::<Command>(&bed_filter.clone().of_kind(MessageKind::Command))
        .await?;
    let frames = bus
        .subscribe::<CameraFrame>(&bed_filter.clone().of_kind(MessageKind::Camera))
        .await?;
    let mut ros = match ros_camera {
        Some(keys) => Some(RosCamera::subscribe(&bus, keys).await?),
        None => None,
    };
    let outputs = Outputs::new(&bus, config.sessions);
    let store = outputs.latest.clone();
    let _latest = queryable::serve(bus.session(), &bed_filter.to_string(), move |query| {
        store.matching(query)
    })
    .await?;
    let _status = board.serve(&bus).await?;
    ready();
    let mut state = Sessions::default();
    tokio::pin!(stop);
    loop {
        let session = tokio::select! {
            () = &mut stop => break,
            o = observations.recv() => {
                let Some(o) = o else { break };
                let session = o.key.session.clone();
                state.observe(&session, o.message);
                session
            }
            t = targets.recv() => {
                let Some(t) = t else { break };
                let session = t.key.session.clone();
                if !state.cancelled.contains(&session) {
                    state.pending.insert(session.clone(), t.message);
                }
                session
            }
            c = commands.recv() => {
                let Some(c) = c else { break };
                on_command(&bus, &outputs, &mut state, &c.message).await?;
                continue;
            }
            f = frames.recv() => {
                let Some(f) = f else { break };
                let session = f.key.session.clone();
                match camera.observe(bus.producer(), f.message).await {
                    Ok(observation) => {
                        bus.publish(&observation).await?;
                        state.observations.insert(session.clone(), observation);
                    }
                    Err(report) => {
                        tracing::warn!(%session, "camera frame refused: {}", report.text);
                        bus.publish(report.as_ref()).await?;
                        continue;
                    }
                }
                session
            }
            s = async { ros.as_mut()?.next().await }, if ros.is_some() => {
                if s.is_none() {
                    ros = None;
                }
                continue;
            }
        };
        if state.touch(&session, config.sessions) && board.recorder_present() == Some(false) {
            tracing::warn!(%session, "no recorder is alive: this session is not being recorded");
        }
        if let (None, Some(target), Some(ros)) = (
            state.observations.get(&session),
            state.pending.get(&session),
            &ros,
        ) {
            ros.frame_for(&bus, &target.envelope.route, config.max_observation_age)
                .await?;
        }
        let (Some(observation), Some(target)) = (
            state.observations.get(&session),
            state.pending.get(&session),
        ) else {
            continue;
        };
        let age_ns = target
            .envelope
            .publish_time_ns
            .saturating_sub(observation.envelope.publish_time_ns);
        if Duration::from_nanos(age_ns) > config.max_observation_age {
            let report = bus.report(
                &observation.envelope,
                ErrorCause::Stale,
                format!(
                    "the latest observation is {:.1} s older than the target (limit {:.1} s); \
                     waiting for a fresh observation",
                    Duration::from_nanos(age_ns).as_secs_f64(),
                    config.max_observation_age.as_secs_f64()
                ),
            );
            tracing::warn!(%session, "stale observation");
            bus.publish(&report).await?;
            state.observations.remove(&session);
            continue;
        }
        let (observation, target) = (observation.clone(), target.clone());
        state.pending.remove(&session);
        let (b, s) = (bus.clone(), stages.clone());
        let t = target.clone();
        let computed =
            tokio::task::spawn_blocking(move || s.run(b.producer(), &observation, &t)).await?;
        match computed {
            Ok(out) => match outputs.publish_all(&out).await {
                Ok(()) => {
                    state.probes.insert(session, (out.probe, 0));
                }
                Err(e) => {
                    // An output that fails validation is a bug, but it must not stop the
                    // bed's agent or leave the target unanswered.
                    tracing::error!(%session, "could not publish the edge outputs: {e:#}");
                    let report = bus
                        .report(
                            &target.envelope,
                            ErrorCause::Internal,
                            format!("could not publish the edge outputs: {e:#}"),
                        )
                        .in_stage("edge");
                    bus.publish(&report).await?;
                }
            },
            Err(e) => {
                tracing::warn!(%session, "edge stages refused: {e}");
                let report = bus
                    .report(&target.envelope, ErrorCause::Stage, e.to_string())
                    .in_stage(e.stage());
                bus.publish(&report).await?;
            }
        }
    }
    Ok(())
}

/// The bed's ROS 2 camera: its topics' subscribers and the latest synchronised frame.
struct RosCamera {
    color: crate::runtime::RawSubscriber,
    depth: crate::runtime::RawSubscriber,
    info: crate::runtime::RawSubscriber,
    latest: RosCameraAssembler,
    /// Image or camera-info samples refused so far.
    refused: u64,
}

impl RosCamera {
    async fn subscribe(bus: &Bus, keys: RosCameraKeys) -> anyhow::Result<Self> {
        tracing::info!(
            color = keys.color,
            depth = keys.depth,
            info = keys.info,
            "ROS 2 camera"
        );
        Ok(Self {
            color: bus.subscribe_raw(&keys.color).await?,
            depth: bus.subscribe_raw(&keys.depth).await?,
            info: bus.subscribe_raw(&keys.info).await?,
            latest: RosCameraAssembler::new(keys),
            refused: 0,
        })
    }

    /// Takes the next sample of any of the topics; `None` once one is closed.
    async fn next(&mut self) -> Option<()> {
        let (part, (key, bytes)) = tokio::select! {
            s = self.color.recv() => (RosPart::Color, s?),
            s = self.depth.recv() => (RosPart::Depth, s?),
            s = self.info.recv() => (RosPart::Info, s?),
        };
        if let Err(e) = self.latest.take(part, &bytes) {
            self.refused += 1;
            // A camera streams: log the first refusal, then every hundredth.
            if self.refused % 100 == 1 {
                tracing::warn!(
                    key,
                    refused = self.refused,
                    "ROS camera sample refused: {e}"
                );
            }
        }
        Some(())
    }

    /// Publishes the latest frame as the `CameraFrame` of `route`, when it is younger than
    /// `max_age`; the agent's own camera subscriber then observes it.
    async fn frame_for(&self, bus: &Bus, route: &Route, max_age: Duration) -> anyhow::Result<()> {
        let Some(captured) = self.latest.latest_ns() else {
            return Ok(());
        };
        let age = Duration::from_nanos(same_schemas::now_ns().saturating_sub(captured));
        if age > max_age {
            tracing::warn!(
                age_s = age.as_secs_f64(),
                "the ROS camera's latest frame is stale"
            );
            return Ok(());
        }
        match self.latest.frame(bus.envelope(route.clone(), [])) {
            Some(Ok(frame)) => {
                bus.publish(&frame).await?;
            }
            Some(Err(e)) => {
                tracing::warn!(session = %route.session, "ROS camera frame refused: {e}");
            }
            None => {}
        }
        Ok(())
    }
}

/// Acts on a command for one of this bed's sessions.
async fn on_command(
    bus: &Bus,
    outputs: &Outputs,
    state: &mut Sessions,
    command: &Command,
) -> anyhow::Result<()> {
    let session = command.envelope.route.session.clone();
    match &command.action {
        CommandAction::Cancel => {
            tracing::info!(%session, "session cancelled");
            state.pending.remove(&session);
            state.observations.remove(&session);
            state.probes.remove(&session);
            state.cancelled.insert(session);
        }
        CommandAction::Reground { .. } => {
            // The cloud agent grounds the session again; the new target replaces this one.
            state.pending.remove(&session);
            state.cancelled.remove(&session);
        }
        CommandAction::NextCandidate => {
            let Some((probe, skipped)) = state.probes.get_mut(&session) else {
                let report = bus.report(
                    &command.envelope,
                    ErrorCause::MissingInput,
                    "next_candidate: no probe initialization for this session yet",
                );
                bus.publish(&report).await?;
                return Ok(());
            };
            *skipped += 1;
            match next_candidates(bus, probe, *skipped, command) {
                Some(next) => outputs.publish(&outputs.probes, &next).await?,
                None => {
                    let report = bus.report(
                        &command.envelope,
                        ErrorCause::NoAccess,
                        format!("next_candidate: all {skipped} candidates have been used"),
                    );
                    bus.publish(&report).await?;
                }
            }
        }
        CommandAction::Acknowledge | CommandAction::Confirm => {}
    }
    Ok(())
}
