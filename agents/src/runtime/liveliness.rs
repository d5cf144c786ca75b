//! Liveliness tokens: each agent declares one, so others can tell who is up (for example
//! whether a recorder is recording).

use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};

use same_schemas::{AgentId, AgentRole, keys};
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::SampleKind;

/// Declares the liveliness token of an agent; it stays alive until dropped.
pub async fn declare(
    session: &Session,
    role: AgentRole,
    agent: &AgentId,
) -> anyhow::Result<LivelinessToken> {
    let key = keys::liveliness(role, agent);
    session
        .liveliness()
        .declare_token(key.clone())
        .await
        .map_err(|e| anyhow::anyhow!("declaring liveliness token {key}: {e}"))
}

/// The agents of one role that are alive now, kept current in the background.
#[derive(Debug, Clone)]
pub struct Presence {
    role: AgentRole,
    alive: Arc<Mutex<BTreeSet<AgentId>>>,
}

impl Presence {
    /// Watches the liveliness tokens of `role`, starting from those already declared, and
    /// logs each arrival and departure.
    pub async fn watch(session: &Session, role: AgentRole) -> anyhow::Result<Self> {
        let alive = Arc::new(Mutex::new(BTreeSet::new()));
        let set = alive.clone();
        let key = keys::liveliness_of_role(role);
        session
            .liveliness()
            .declare_subscriber(key.clone())
            .history(true)
            .callback(move |sample| {
                if let Some((_, agent)) = keys::agent_of_key(sample.key_expr().as_str())
                    && let Ok(mut set) = set.lock()
                {
                    match sample.kind() {
                        SampleKind::Put => {
                            tracing::info!(role = role.as_str(), %agent, "peer alive");
                            set.insert(agent);
                        }
                        SampleKind::Delete => {
                            set.remove(&agent);
                            let alive = set.len();
                            if alive == 0 {
                                tracing::warn!(role = role.as_str(), %agent, "peer gone; none alive");
                            } else {
                                tracing::info!(role = role.as_str(), %agent, alive, "peer gone");
                            }
                        }
                    }
                }
            })
            .background()
            .await
            .map_err(|e| anyhow::anyhow!("watching liveliness {key}: {e}"))?;
        Ok(Self { role, alive })
    }

    /// The role watched.
    pub fn role(&self) -> AgentRole {
        self.role
    }

    /// The agents alive now.
    pub fn alive(&self) -> BTreeSet<AgentId> {
        self.alive.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Whether any agent of the role is alive.
    pub fn any(&self) -> bool {
        self.alive.lock().is_ok_and(|s| !s.is_empty())
    }
}
