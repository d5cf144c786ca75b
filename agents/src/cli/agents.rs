//! `same cloud` and `same edge --site S --bed B`: the agents as processes, until Ctrl-C or
//! SIGTERM. Each declares its liveliness token.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use same_schemas::{AgentId, AgentRole, BedId, SiteId};

use super::ground::{self, Method};
use crate::edge_stages::EdgeStages;
use crate::runtime::{Bus, ZenohArgs, liveliness, shutdown};
use crate::{cloud_agent, edge_agent};

/// Options of `same cloud`.
#[derive(Debug, clap::Args)]
pub struct CloudArgs {
    /// Retrieval method.
    #[arg(long, value_enum, default_value_t = Method::Dense)]
    pub method: Method,
    /// Models directory (default `$SAME_MODELS_DIR`, else `~/.cache/same/models`).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
    /// This agent's id (default: random).
    #[arg(long)]
    pub agent_id: Option<AgentId>,
}

/// Options of `same edge`.
#[derive(Debug, clap::Args)]
pub struct EdgeArgs {
    /// The site this bedside belongs to.
    #[arg(long)]
    pub site: SiteId,
    /// The bed.
    #[arg(long)]
    pub bed: BedId,
    /// This agent's id (default: `edge-<site>-<bed>`).
    #[arg(long)]
    pub agent_id: Option<AgentId>,
}

pub async fn run_cloud(zenoh: &ZenohArgs, args: CloudArgs) -> anyhow::Result<ExitCode> {
    let loaded = ground::load_grounder(args.method, None, args.models_dir.clone())?;
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-cloud"));
    let agent = args.agent_id.unwrap_or_else(AgentId::random);
    let _token = liveliness::declare(&session, AgentRole::Cloud, &agent).await?;
    tracing::info!(%agent, "cloud agent up");
    cloud_agent::run(
        bus,
        Arc::new(loaded.grounder),
        loaded.assets,
        || tracing::info!("cloud agent ready"),
        shutdown::signal(),
    )
    .await?;
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}

pub async fn run_edge(zenoh: &ZenohArgs, args: EdgeArgs) -> anyhow::Result<ExitCode> {
    let stages = Arc::new(EdgeStages::committed()?);
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-edge"));
    let agent = match args.agent_id {
        Some(a) => a,
        None => AgentId::new(format!("edge-{}-{}", args.site, args.bed))?,
    };
    let _token = liveliness::declare(&session, AgentRole::Edge, &agent).await?;
    tracing::info!(%agent, site = %args.site, bed = %args.bed, "edge agent up");
    edge_agent::run(
        bus,
        stages,
        args.site,
        args.bed,
        || tracing::info!("edge agent ready"),
        shutdown::signal(),
    )
    .await?;
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}
