//! `same cloud` and `same edge --site S --bed B`: the agents as processes, until Ctrl-C or
//! SIGTERM. Each declares its liveliness token.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use same_schemas::{AgentId, AgentRole, BedId, SiteId};

use super::ground::{self, Method};
use crate::cloud_agent::{CloudAgent, CloudConfig};
use crate::edge_agent::{EdgeAgent, EdgeConfig};
use crate::edge_camera::CameraFront;
use crate::edge_stages::{BedConfig, EdgeStages};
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
    /// The local LLM refinement stage (off by default: it does not beat retrieval alone).
    #[arg(long, value_enum, default_value_t = ground::LlmSwitch::DEFAULT)]
    pub llm: ground::LlmSwitch,
    /// Complaints that may wait for a worker; more are refused with a `busy` error.
    #[arg(long, default_value_t = CloudConfig::default().queue_capacity)]
    pub queue: usize,
    /// Complaints grounded at the same time.
    #[arg(long, default_value_t = CloudConfig::default().workers)]
    pub workers: usize,
    /// Time budget per complaint, seconds; past it a `timeout` error is published.
    #[arg(long, default_value_t = CloudConfig::default().timeout.as_secs_f64())]
    pub timeout_s: f64,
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
    /// The bed's robot configuration (JSON5): `camera -> robot_base` extrinsic, probe TCP
    /// offset, observation age limit. Example: `deploy/edge/bed.json5`.
    #[arg(long)]
    pub bed_config: Option<PathBuf>,
    /// Models directory, for the camera model (BlazePose); default `$SAME_MODELS_DIR`, else
    /// `~/.cache/same/models`. Without it, camera frames are refused with an error report.
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
}

pub async fn run_cloud(zenoh: &ZenohArgs, args: CloudArgs) -> anyhow::Result<ExitCode> {
    let loaded = ground::load_grounder_with(args.method, None, args.models_dir.clone(), args.llm)?;
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-cloud"));
    let agent = args.agent_id.unwrap_or_else(AgentId::random);
    let _token = liveliness::declare(&session, AgentRole::Cloud, &agent).await?;
    tracing::info!(%agent, "cloud agent up");
    anyhow::ensure!(
        args.timeout_s.is_finite() && args.timeout_s > 0.0,
        "--timeout-s must be a positive number of seconds"
    );
    let config = CloudConfig {
        queue_capacity: args.queue,
        workers: args.workers,
        timeout: Duration::from_secs_f64(args.timeout_s),
        ..CloudConfig::default()
    };
    let cloud =
        CloudAgent::new(bus, Arc::new(loaded.grounder), loaded.assets, agent).with_config(config);
    cloud_agent::run(
        cloud,
        || tracing::info!("cloud agent ready"),
        shutdown::signal(),
    )
    .await?;
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}

pub async fn run_edge(zenoh: &ZenohArgs, args: EdgeArgs) -> anyhow::Result<ExitCode> {
    let bed = match &args.bed_config {
        Some(path) => BedConfig::load(path)?,
        None => BedConfig::default(),
    };
    let stages = Arc::new(EdgeStages::committed()?.with_bed(&bed)?);
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-edge"));
    let agent = match args.agent_id {
        Some(a) => a,
        None => AgentId::new(format!("edge-{}-{}", args.site, args.bed))?,
    };
    let _token = liveliness::declare(&session, AgentRole::Edge, &agent).await?;
    tracing::info!(%agent, site = %args.site, bed = %args.bed, "edge agent up");
    let config = EdgeConfig {
        max_observation_age: Duration::from_secs_f64(bed.max_observation_age_s),
        ..EdgeConfig::default()
    };
    let models = args
        .models_dir
        .unwrap_or_else(same_schemas::local::models_dir);
    let camera = CameraFront::load(&models)?;
    let edge = EdgeAgent::new(bus, stages, args.site, args.bed, agent, config)
        .await?
        .with_camera(camera, bed.ros_camera.clone());
    edge_agent::run(
        edge,
        || tracing::info!("edge agent ready"),
        shutdown::signal(),
    )
    .await?;
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}
