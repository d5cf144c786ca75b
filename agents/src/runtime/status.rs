//! An agent's status: its role, state, work-queue load, the input its bus rejected and the
//! reports about it that were suppressed, and whether the peers it depends on (a recorder, a
//! cloud agent) are alive, served on its status queryable
//! (`same/status/v1/<role>/<agent>`).

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

use same_schemas::{
    AgentId, AgentRole, AgentState, AgentStatus, AssetRef, SCHEMA_VERSION, codec, keys,
};

use super::bus::{Bus, not_applicable_route};
use super::liveliness::Presence;
use super::queryable::{Served, serve};

/// The live counters behind an agent's status. Cheap to clone; clones share the counters.
#[derive(Debug, Clone)]
pub struct StatusBoard {
    role: AgentRole,
    agent: AgentId,
    started: Instant,
    assets: Arc<Vec<AssetRef>>,
    queue_depth: Arc<AtomicU32>,
    queue_capacity: u32,
    watched: Vec<Presence>,
}

impl StatusBoard {
    /// The board of agent `agent` in `role`, whose work queue holds `queue_capacity` jobs.
    /// `assets` are the asset versions it serves with.
    pub fn new(
        role: AgentRole,
        agent: AgentId,
        assets: Vec<AssetRef>,
        queue_capacity: usize,
    ) -> Self {
        Self {
            role,
            agent,
            started: Instant::now(),
            assets: Arc::new(assets),
            queue_depth: Arc::new(AtomicU32::new(0)),
            queue_capacity: u32::try_from(queue_capacity).unwrap_or(u32::MAX),
            watched: Vec::new(),
        }
    }

    /// The same board, also watching `peers`: the status is degraded, with a warning, while
    /// none of them is alive.
    #[must_use]
    pub fn watching(mut self, peers: Presence) -> Self {
        self.watched.push(peers);
        self
    }

    /// The agent this board describes.
    pub fn agent(&self) -> &AgentId {
        &self.agent
    }

    /// A job entered the queue.
    pub fn enqueued(&self) {
        self.queue_depth.fetch_add(1, Ordering::Relaxed);
    }

    /// A job left the queue.
    pub fn dequeued(&self) {
        let _ = self
            .queue_depth
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |d| d.checked_sub(1));
    }

    /// Whether a recorder is alive; `None` when this board does not watch recorders.
    pub fn recorder_present(&self) -> Option<bool> {
        self.present(AgentRole::Recorder)
    }

    /// Whether an agent of `role` is alive; `None` when this board does not watch the role.
    pub fn present(&self, role: AgentRole) -> Option<bool> {
        self.watched
            .iter()
            .find(|p| p.role() == role)
            .map(Presence::any)
    }

    /// The status now, in an envelope from `bus`.
    pub fn snapshot(&self, bus: &Bus) -> AgentStatus {
        let queue_depth = self.queue_depth.load(Ordering::Relaxed);
        let warnings: Vec<String> = self
            .watched
            .iter()
            .filter(|p| !p.any())
            .map(|p| absence_warning(p.role()))
            .collect();
        let state = if queue_depth >= self.queue_capacity {
            AgentState::Busy
        } else if warnings.is_empty() {
            AgentState::Ready
        } else {
            AgentState::Degraded
        };
        AgentStatus {
            schema_version: SCHEMA_VERSION,
            envelope: bus
                .envelope(not_applicable_route(), [])
                .with_assets(self.assets.iter().cloned()),
            role: self.role,
            agent_id: self.agent.clone(),
            state,
            queue_depth,
            queue_capacity: self.queue_capacity,
            recorder_present: self.recorder_present(),
            cloud_present: self.present(AgentRole::Cloud),
            warnings,
            rejected: bus.rejected() + bus.overflowed(),
            suppressed_reports: bus.suppressed_reports(),
            uptime_s: self.started.elapsed().as_secs_f64(),
        }
    }

    /// Serves this board on the agent's status queryable until the handle is dropped.
    pub async fn serve(&self, bus: &Bus) -> anyhow::Result<Served> {
        let key = keys::status_queryable(self.role, &self.agent);
        let (board, reply_bus) = (self.clone(), bus.clone());
        let reply_key = key.clone();
        serve(bus.session(), &key, move |_| {
            codec::encode(&board.snapshot(&reply_bus))
                .map(|bytes| vec![(reply_key.clone(), bytes)])
                .unwrap_or_default()
        })
        .await
    }
}

/// What it means that no agent of `role` is alive, for an agent that depends on one.
fn absence_warning(role: AgentRole) -> String {
    match role {
        AgentRole::Recorder => "no recorder is alive: sessions are not being recorded".to_owned(),
        AgentRole::Cloud => {
            "no cloud agent is alive: new complaints are not being grounded".to_owned()
        }
        other => format!("no {} agent is alive", other.as_str()),
    }
}
