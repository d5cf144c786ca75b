//! The `same` command line: `same <verb>`.

mod agents;
mod anatomy;
mod audit;
mod bench;
mod bench_e2e;
mod bench_fuzz;
mod build;
mod demo;
mod deploy;
mod duration;
mod eval;
mod eval_ari;
mod eval_ati;
mod export;
mod fit;
pub mod ground;
mod inspect;
mod models;
mod observe;
mod phantoms;
mod probe;
mod progress;
mod publish;
mod record;
mod recover;
mod replay;
mod report;
mod robot;
mod router;
mod schema;
mod synth;
mod train;
mod triage;
mod watch;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::runtime::{ZenohArgs, logging};

/// SAMe: Semantic Anatomy Mapping Engine. Research and engineering of robotic ultrasound
/// initialization; not for diagnosis.
#[derive(Debug, Parser)]
#[command(name = "same", version, about, propagate_version = true)]
pub struct Cli {
    /// The session options of the verbs that talk Zenoh, before the verb
    /// (`same --zenoh-config FILE cloud`); after the verb they override these.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    #[command(subcommand)]
    pub command: Command,
}

/// A verb that opens a Zenoh session: its session options (listed in its `--help`) and its
/// own arguments. Verbs without a session take their arguments alone, so their `--help`
/// lists no session options.
#[derive(Debug, clap::Args)]
pub struct OnBus<A: clap::Args> {
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    #[command(flatten)]
    pub args: A,
}

impl<A: clap::Args> OnBus<A> {
    /// The session options: those after the verb, else those before it.
    fn session(&self, before: &ZenohArgs) -> ZenohArgs {
        let after = &self.zenoh;
        let list = |a: &Vec<String>, b: &Vec<String>| (if a.is_empty() { b } else { a }).clone();
        ZenohArgs {
            zenoh_config: after
                .zenoh_config
                .clone()
                .or_else(|| before.zenoh_config.clone()),
            mode: after.mode.or(before.mode),
            connect: list(&after.connect, &before.connect),
            listen: list(&after.listen, &before.listen),
            no_multicast: after.no_multicast || before.no_multicast,
            loopback: after.loopback || before.loopback,
        }
    }
}

/// The verbs.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the cloud agent: complaints in, grounded targets out (CSG).
    Cloud(OnBus<agents::CloudArgs>),
    /// Run the edge agent of one bed: observations and targets in, anatomy and probe poses out.
    Edge(OnBus<agents::EdgeArgs>),
    /// Publish a complaint for a bed and wait for its target and probe initialization.
    Triage(OnBus<triage::Args>),
    /// Run the robot-side client of one bed: check, execute and report probe poses.
    Robot(OnBus<robot::Args>),
    /// Run the whole chain in one process (triage, cloud, edge, robot, recorder) and record it.
    Demo(demo::Args),
    /// Run an in-process Zenoh router.
    Router(OnBus<router::Args>),
    /// Pretty-print live messages.
    Watch(OnBus<watch::Args>),
    /// Validate a message file, then put it on its key.
    Publish(OnBus<publish::Args>),
    /// Print the JSON Schemas of the messages (or an example message).
    Schema(schema::Args),
    /// Fetch or check the pinned models.
    Models(models::Args),
    /// Generate the secure router configuration, or check deployment config files.
    Deploy(deploy::Args),
    /// Build a committed asset from `../shared` (`same build db`).
    Build(build::Args),
    /// Ground a complaint (CSG) offline: organ, task and locations with evidence.
    Ground(ground::Args),
    /// Record live messages to MCAP (rotating per session and size).
    Record(OnBus<record::Args>),
    /// Summarise a recording: channels, counts, sessions, metadata, pipeline chains.
    Inspect(inspect::Args),
    /// Rewrite a truncated recording into a valid one, keeping every complete chunk.
    Recover(recover::Args),
    /// Fit the body model to an observation or a skin mesh; write a `BodyState`.
    Fit(fit::Args),
    /// Render a synthetic RGB-D frame of the body model (observation, depth, RGB). Synthetic.
    Synth(synth::Args),
    /// One RGB-D frame to a body observation: BlazePose landmarks in 3D and the skin mesh.
    Observe(observe::Args),
    /// Body fit and ARI offline: organs (centroid, extent, landmarks, uncertainty) and bones.
    Anatomy(anatomy::Args),
    /// Body fit, ARI and ATI offline: probe candidates and poses for an organ's targets.
    Probe(probe::Args),
    /// Re-run the stages from a recording's inputs and compare every output's content.
    Audit(audit::Args),
    /// Republish a recording's inputs (or everything) with the original timing.
    Replay(OnBus<replay::Args>),
    /// Export the executed poses of recordings as a JSONL dataset.
    Export(export::Args),
    /// Benchmarks (`same bench record`, `same bench e2e`).
    Bench(bench::Args),
    /// Evaluate a stage against a labelled set (`same eval csg`).
    Eval(eval::Args),
    /// Train a committed asset (`same train prior --cohort DIR`).
    Train(train::Args),
}

/// Parses the command line, runs it, and maps errors to a non-zero exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    logging::init();
    match run(cli) {
        Ok(code) => code,
        // A reader that stops early (`same watch | head -3`) is not a failure.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Whether `e` is, or was caused by, writing to a pipe whose reader has gone.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match &cli.command {
        Command::Schema(args) => return schema::run(args),
        Command::Models(args) => return models::run(args),
        Command::Inspect(args) => return inspect::run(args),
        Command::Build(args) => return build::run(args),
        Command::Deploy(args) => return deploy::run(args),
        Command::Ground(args) => return ground::run(args),
        Command::Recover(args) => return recover::run(args),
        Command::Fit(args) => return fit::run(args),
        Command::Synth(args) => return synth::run(args),
        Command::Observe(args) => return observe::run(args),
        Command::Anatomy(args) => return anatomy::run(args),
        Command::Probe(args) => return probe::run(args),
        Command::Export(args) => return export::run(args),
        Command::Bench(args) => return bench::run(args),
        Command::Eval(args) => return eval::run(args),
        Command::Train(args) => return train::run(args),
        _ => {}
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        match cli.command {
            Command::Demo(args) => demo::run(args).await,
            Command::Cloud(v) => agents::run_cloud(&v.session(&cli.zenoh), v.args).await,
            Command::Edge(v) => agents::run_edge(&v.session(&cli.zenoh), v.args).await,
            Command::Router(v) => router::run(&v.session(&cli.zenoh), v.args).await,
            Command::Triage(v) => triage::run(&v.session(&cli.zenoh), v.args).await,
            Command::Robot(v) => robot::run(&v.session(&cli.zenoh), v.args).await,
            Command::Watch(v) => watch::run(&v.session(&cli.zenoh), v.args).await,
            Command::Publish(v) => publish::run(&v.session(&cli.zenoh), v.args).await,
            Command::Record(v) => record::run(&v.session(&cli.zenoh), v.args).await,
            Command::Audit(args) => audit::run(args).await,
            Command::Replay(v) => replay::run(&v.session(&cli.zenoh), v.args).await,
            Command::Schema(_)
            | Command::Models(_)
            | Command::Inspect(_)
            | Command::Recover(_)
            | Command::Anatomy(_)
            | Command::Probe(_)
            | Command::Export(_)
            | Command::Bench(_)
            | Command::Eval(_)
            | Command::Train(_)
            | Command::Build(_)
            | Command::Deploy(_)
            | Command::Fit(_)
            | Command::Synth(_)
            | Command::Observe(_)
            | Command::Ground(_) => {
                unreachable!("handled above")
            }
        }
    })
}
