//! The cloud agent: complaints in, grounded targets out. It only wires CSG to the bus.
//!
//! Complaints enter a bounded work queue. When the queue is full the complaint is refused at
//! once with a `busy` `ErrorReport`, so a flood degrades into explicit refusals and never into
//! unbounded memory. Each complaint has a time budget; past it the agent publishes a `timeout`
//! `ErrorReport` instead of the target. Targets go out through advanced publishers with a
//! history cache, so an edge agent that joins late still receives its session's target. A
//! `reground` command grounds the session's complaint again (with the amended text, if any).

use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use std::time::Duration;

use same_cloud::ground::Grounder;
use same_schemas::{
    AgentId, AgentRole, AssetRef, Command, CommandAction, Complaint, Envelope, ErrorCause,
    ErrorReport, GroundedTarget, KeyFilter, MessageKind, Producer, SCHEMA_VERSION, SessionId,
    StageLatency,
};
use tokio::sync::mpsc;

use crate::runtime::{Bus, HistoryPublishers, StatusBoard};

/// The cloud agent's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CloudConfig {
    /// Complaints that may wait for a worker; more are refused as busy.
    pub queue_capacity: usize,
    /// Complaints grounded at the same time.
    pub workers: usize,
    /// The time budget of one complaint, from dequeue to target.
    pub timeout: Duration,
    /// Recent sessions whose target publisher (history) and complaint (for `reground`) are
    /// kept.
    pub sessions: usize,
}

impl Default for CloudConfig {
    /// 64 queued complaints, 1 worker, 10 s per complaint, 256 recent sessions.
    fn default() -> Self {
        Self {
            queue_capacity: 64,
            workers: 1,
            timeout: Duration::from_secs(10),
            sessions: 256,
        }
    }
}

/// Grounds one complaint into a `GroundedTarget`, or the `ErrorReport` that says why not;
/// `producer` stamps the envelopes.
pub fn ground(
    producer: &Producer,
    grounder: &Grounder,
    assets: &[AssetRef],
    complaint: &Complaint,
) -> Result<GroundedTarget, Box<ErrorReport>> {
    let started = std::time::Instant::now();
    let envelope = Envelope::new(complaint.envelope.route.clone(), producer.clone())
        .with_parents([complaint.envelope.message_id.clone()])
        .with_assets(assets.iter().cloned());
    match grounder.ground(&complaint.text) {
        Ok(g) => {
            let mut envelope = envelope;
            envelope.latencies.push(StageLatency {
                stage: "csg".into(),
                duration_ns: u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX),
            });
            Ok(GroundedTarget {
                schema_version: SCHEMA_VERSION,
                envelope,
                complaint_id: complaint.complaint_id.clone(),
                complaint_message: complaint.envelope.message_id.clone(),
                primary: g.primary,
                secondary: g.secondary,
                evidence: g.evidence,
                method: g.method.clone(),
                low_confidence: g.low_confidence,
            })
        }
        Err(e) => Err(Box::new(
            ErrorReport::answering(
                &complaint.envelope,
                producer.clone(),
                ErrorCause::Stage,
                e.to_string(),
            )
            .in_stage("csg")
            .at_field("text"),
        )),
    }
}

/// The shared, read-only parts of the agent that every worker uses.
struct Worker {
    bus: Bus,
    grounder: Arc<Grounder>,
    assets: Vec<AssetRef>,
    timeout: Duration,
    targets: HistoryPublishers<GroundedTarget>,
    board: StatusBoard,
}

impl Worker {
    /// Grounds `complaint` within the time budget and publishes the target or the error.
    async fn serve(self: Arc<Self>, complaint: Complaint) -> anyhow::Result<()> {
        let worker = self.clone();
        let c = complaint.clone();
        let job = tokio::task::spawn_blocking(move || {
            ground(worker.bus.producer(), &worker.grounder, &worker.assets, &c)
        });
        let outcome = tokio::time::timeout(self.timeout, job).await;
        self.board.dequeued();
        match outcome {
            Ok(joined) => match joined? {
                Ok(target) => self.targets.publish(&target).await.map(|_| ())?,
                Err(report) => self.bus.publish(report.as_ref()).await.map(|_| ())?,
            },
            Err(_) => {
                let report = self
                    .bus
                    .report(
                        &complaint.envelope,
                        ErrorCause::Timeout,
                        format!(
                            "grounding took longer than its budget of {:.1} s",
                            self.timeout.as_secs_f64()
                        ),
                    )
                    .in_stage("csg");
                self.bus.publish(&report).await?;
            }
        }
        Ok(())
    }
}

/// The complaints of recent sessions, for `reground`; the oldest session is forgotten first.
struct RecentComplaints {
    capacity: usize,
    by_session: BTreeMap<SessionId, Complaint>,
    order: VecDeque<SessionId>,
}

impl RecentComplaints {
    fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            by_session: BTreeMap::new(),
            order: VecDeque::new(),
        }
    }

    fn insert(&mut self, complaint: &Complaint) {
        let session = complaint.envelope.route.session.clone();
        if self
            .by_session
            .insert(session.clone(), complaint.clone())
            .is_some()
        {
            self.order.retain(|s| *s != session);
        }
        self.order.push_back(session);
        while self.order.len() > self.capacity {
            if let Some(old) = self.order.pop_front() {
                self.by_session.remove(&old);
            }
        }
    }

    /// The complaint to ground again for `command`: the session's last complaint, with the
    /// amended text if the command carries one, computed from the command.
    fn reground(&self, bus: &Bus, command: &Command) -> Option<Complaint> {
        let CommandAction::Reground { text } = &command.action else {
            return None;
        };
        let original = self.by_session.get(&command.envelope.route.session)?;
        let mut complaint = original.clone();
        if let Some(text) = text {
            complaint.text.clone_from(text);
        }
        complaint.envelope = bus.envelope(
            original.envelope.route.clone(),
            [
                original.envelope.message_id.clone(),
                command.envelope.message_id.clone(),
            ],
        );
        Some(complaint)
    }
}

/// A cloud agent, ready to run.
#[derive(Debug)]
pub struct CloudAgent {
    pub bus: Bus,
    pub grounder: Arc<Grounder>,
    /// The assets the grounder was built from, stamped on every target.
    pub assets: Vec<AssetRef>,
    pub config: CloudConfig,
    /// Its status, served on its status queryable.
    pub board: StatusBoard,
}

impl CloudAgent {
    /// The agent `agent` with the default limits.
    pub fn new(bus: Bus, grounder: Arc<Grounder>, assets: Vec<AssetRef>, agent: AgentId) -> Self {
        let config = CloudConfig::default();
        let board = StatusBoard::new(
            AgentRole::Cloud,
            agent,
            assets.clone(),
            config.queue_capacity,
        );
        Self {
            bus,
            grounder,
            assets,
            config,
            board,
        }
    }

    /// The same agent with other limits.
    #[must_use]
    pub fn with_config(mut self, config: CloudConfig) -> Self {
        self.board = StatusBoard::new(
            AgentRole::Cloud,
            self.board.agent().clone(),
            self.assets.clone(),
            config.queue_capacity,
        );
        self.config = config;
        self
    }
}

/// Serves complaints until `stop` resolves; `ready` is called once it is subscribed.
pub async fn run(
    agent: CloudAgent,
    ready: impl FnOnce(),
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let CloudAgent {
        bus,
        grounder,
        assets,
        config,
        board,
    } = agent;
    let complaints = bus
        .subscribe::<Complaint>(&KeyFilter::kind(MessageKind::Complaint))
        .await?;
    let commands = bus
        .subscribe::<Command>(&KeyFilter::kind(MessageKind::Command))
        .await?;
    let _status = board.serve(&bus).await?;
    let worker = Arc::new(Worker {
        bus: bus.clone(),
        grounder,
        assets,
        timeout: config.timeout,
        targets: HistoryPublishers::new(bus.clone(), config.sessions),
        board: board.clone(),
    });
    let (queue, jobs) = mpsc::channel::<Complaint>(config.queue_capacity.max(1));
    let jobs = Arc::new(tokio::sync::Mutex::new(jobs));
    let mut workers = tokio::task::JoinSet::new();
    for _ in 0..config.workers.max(1) {
        let (worker, jobs) = (worker.clone(), jobs.clone());
        workers.spawn(async move {
            loop {
                let next = jobs.lock().await.recv().await;
                let Some(complaint) = next else { break };
                if let Err(e) = worker.clone().serve(complaint).await {
                    tracing::error!("cloud worker: {e:#}");
                }
            }
        });
    }
    ready();
    let mut recent = RecentComplaints::new(config.sessions);
    tokio::pin!(stop);
    loop {
        let complaint = tokio::select! {
            () = &mut stop => break,
            c = complaints.recv() => match c {
                Some(c) => {
                    recent.insert(&c.message);
                    c.message
                }
                None => break,
            },
            c = commands.recv() => match c {
                Some(c) if matches!(c.message.action, CommandAction::Reground { .. }) => {
                    match recent.reground(&bus, &c.message) {
                        Some(complaint) => complaint,
                        None => {
                            let report = bus.report(
                                &c.message.envelope,
                                ErrorCause::MissingInput,
                                "reground: this agent holds no complaint of the session",
                            )
                            .in_stage("csg");
                            bus.publish(&report).await?;
                            continue;
                        }
                    }
                }
                Some(_) => continue,
                None => break,
            },
        };
        board.enqueued();
        if let Err(mpsc::error::TrySendError::Full(refused)) = queue.try_send(complaint) {
            board.dequeued();
            let report = bus
                .report(
                    &refused.envelope,
                    ErrorCause::Busy,
                    format!(
                        "the cloud agent's queue is full ({} complaints waiting); retry later",
                        config.queue_capacity
                    ),
                )
                .in_stage("csg");
            tracing::warn!(session = %refused.envelope.route.session, "busy: complaint refused");
            bus.publish(&report).await?;
        }
    }
    drop(queue);
    workers.abort_all();
    Ok(())
}
