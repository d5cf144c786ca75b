//! An agent's status: its role, state, work-queue load and whether a recorder is present,
//! served on its status queryable (`same/status/v1/<role>/<agent>`).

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
    recorders: Option<Presence>,
}

impl StatusBoard {
    /// The board of agent `agent` in `role`, whose work queue holds `queue_capacity` jobs.
    /// `assets` are the asset versions it serves with; `recorders`, when given, is watched
    /// so the status warns when no recorder is alive.
    pub fn new(
        role: AgentRole,
        agent: AgentId,
        assets: Vec<AssetRef>,
        queue_capacity: usize,
        recorders: Option<Presence>,
    ) -> Self {
        Self {
            role,
            agent,
            started: Instant::now(),
            assets: Arc::new(assets),
            queue_depth: Arc::new(AtomicU32::new(0)),
            queue_capacity: u32::try_from(queue_capacity).unwrap_or(u32::MAX),
            recorders,
        }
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
        self.recorders.as_ref().map(Presence::any)
    }

    /// The status now, in an envelope from `bus`.
    pub fn snapshot(&self, bus: &Bus) -> AgentStatus {
        let queue_depth = self.queue_depth.load(Ordering::Relaxed);
        let recorder_present = self.recorder_present();
        let mut warnings = Vec::new();
        if recorder_present == Some(false) {
            warnings.push("no recorder is alive: sessions are not being recorded".to_owned());
        }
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
            recorder_present,
            warnings,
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
