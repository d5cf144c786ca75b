//! The `same` command line: `same <verb>`.

mod agents;
mod build;
mod demo;
mod ground;
mod inspect;
mod models;
mod publish;
mod record;
mod recover;
mod router;
mod schema;
mod watch;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::runtime::{ZenohArgs, logging};

/// SAMe: Semantic Anatomy Mapping Engine. Research and engineering of robotic ultrasound
/// initialization; not for diagnosis.
#[derive(Debug, Parser)]
#[command(name = "same", version, about, propagate_version = true)]
pub struct Cli {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    #[command(subcommand)]
    pub command: Command,
}

/// The verbs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the cloud agent: complaints in, grounded targets out (CSG).
    Cloud(agents::CloudArgs),
    /// Run the edge agent of one bed: observations and targets in, anatomy and probe poses out.
    Edge(agents::EdgeArgs),
    /// Run the whole chain in one process (triage, cloud, edge, robot, recorder) and record it.
    Demo(demo::Args),
    /// Run an in-process Zenoh router.
    Router(router::Args),
    /// Pretty-print live messages.
    Watch(watch::Args),
    /// Validate a message file, then put it on its key.
    Publish(publish::Args),
    /// Print the JSON Schemas of the messages (or an example message).
    Schema(schema::Args),
    /// Fetch or check the pinned models.
    Models(models::Args),
    /// Build a committed asset from `../shared` (`same build db`).
    Build(build::Args),
    /// Ground a complaint (CSG) offline: organ, task and locations with evidence.
    Ground(ground::Args),
    /// Record live messages to MCAP (rotating per session and size).
    Record(record::Args),
    /// Summarise a recording: channels, counts, sessions, metadata, pipeline chains.
    Inspect(inspect::Args),
    /// Rewrite a truncated recording into a valid one, keeping every complete chunk.
    Recover(recover::Args),
}

/// Parses the command line, runs it, and maps errors to a non-zero exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    logging::init();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Command::Schema(args) => return schema::run(args),
        Command::Models(args) => return models::run(args),
        Command::Inspect(args) => return inspect::run(args),
        Command::Build(args) => return build::run(args),
        Command::Ground(args) => return ground::run(args),
        Command::Recover(args) => return recover::run(args),
        _ => {}
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        match cli.command {
            Command::Demo(args) => demo::run(args).await,
            Command::Cloud(args) => agents::run_cloud(&cli.zenoh, args).await,
            Command::Edge(args) => agents::run_edge(&cli.zenoh, args).await,
            Command::Router(args) => router::run(&cli.zenoh, args).await,
            Command::Watch(args) => watch::run(&cli.zenoh, args).await,
            Command::Publish(args) => publish::run(&cli.zenoh, args).await,
            Command::Record(args) => record::run(&cli.zenoh, args).await,
            Command::Schema(_)
            | Command::Models(_)
            | Command::Inspect(_)
            | Command::Recover(_)
            | Command::Build(_)
            | Command::Ground(_) => {
                unreachable!("handled above")
            }
        }
    })
}
