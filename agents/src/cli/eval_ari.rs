//! `same eval ari`: the ARI evaluation (`same_edge::ari::eval`) on the ICRP 110 phantoms
//! (leave-one-subject-out) and their held-out virtual subjects; writes `docs/results/ari.md`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use super::phantoms;
use same_edge::ari::eval::report;
use same_edge::ari::eval::{Protocol, run};
use same_edge::ari::recipe;

/// Options of `same eval ari`.
#[derive(Debug, clap::Args)]
pub struct AriArgs {
    /// The anatomy data folder (with `icrp110/`).
    #[arg(long, default_value = "../shared/data/anatomy")]
    pub data: PathBuf,
    /// Virtual subjects per real subject.
    #[arg(long = "virtual", default_value_t = recipe::VIRTUAL_PER_SUBJECT)]
    pub virtual_per_subject: usize,
    /// Virtual subjects of each real one that train the virtual-split prior (the rest are
    /// held out).
    #[arg(long, default_value_t = 16)]
    pub virtual_training: usize,
    /// Seed of the virtual population.
    #[arg(long, default_value_t = recipe::POPULATION_SEED)]
    pub seed: u64,
    /// Write the Markdown report to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[command(flatten)]
    pub ablation: phantoms::Ablation,
}

/// Runs `same eval ari`.
pub fn run_ari(args: &AriArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.virtual_training < args.virtual_per_subject,
        "--virtual-training must be below --virtual, so that some virtual subjects are held out"
    );
    let start = Instant::now();
    let protocol = Protocol {
        virtual_per_subject: args.virtual_per_subject,
        virtual_training: args.virtual_training,
        seed: args.seed,
        ..Protocol::default()
    };
    let spinner = super::progress::spinner();
    spinner.set_message("importing the phantoms");
    let mut phantoms = phantoms::import(&args.data)?;
    phantoms.leave_out(&args.ablation)?;
    let out = run(
        &phantoms.subjects,
        &phantoms.training_only,
        &protocol,
        |step| spinner.set_message(step.to_string()),
    )?;
    spinner.finish_and_clear();
    let command = format!(
        "same eval ari --virtual {} --virtual-training {} --seed {}",
        args.virtual_per_subject, args.virtual_training, args.seed
    );
    let meta = phantoms.meta(command, args.report.as_ref(), start)?;
    let md = report::document(&out, &meta);
    phantoms::publish(&md, args.report.as_deref())?;
    Ok(ExitCode::SUCCESS)
}
