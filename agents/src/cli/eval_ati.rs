//! `same eval ati`: the simulated ATI evaluation (`same_edge::ati::eval`) on the ICRP 110
//! phantoms and their held-out virtual subjects; writes `docs/results/ati.md`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use same_edge::ati::eval::cohort;
use same_edge::ati::eval::{Protocol, report};

use super::phantoms;

/// Options of `same eval ati`.
#[derive(Debug, clap::Args)]
pub struct AtiArgs {
    /// The anatomy data folder (with `icrp110/`).
    #[arg(long, default_value = "../shared/data/anatomy")]
    pub data: PathBuf,
    /// Trials per real subject.
    #[arg(long, default_value_t = 20)]
    pub trials: usize,
    /// Trials per held-out virtual subject.
    #[arg(long, default_value_t = 5)]
    pub virtual_trials: usize,
    /// Seed of the trials.
    #[arg(long, default_value_t = 20_240_110)]
    pub seed: u64,
    /// Write the Markdown report to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[command(flatten)]
    pub ablation: phantoms::Ablation,
}

/// Runs `same eval ati`.
pub fn run(args: &AtiArgs) -> anyhow::Result<ExitCode> {
    let start = Instant::now();
    let protocol = Protocol {
        trials_real: args.trials,
        trials_virtual: args.virtual_trials,
        seed: args.seed,
        ..Protocol::default()
    };
    let spinner = super::progress::spinner();
    spinner.set_message("importing the phantoms");
    let mut phantoms = phantoms::import(&args.data)?;
    phantoms.leave_out(&args.ablation)?;
    let run = cohort::run(
        &phantoms.subjects,
        &phantoms.training_only,
        &protocol,
        |step| spinner.set_message(step.to_string()),
    )?;
    spinner.finish_and_clear();
    let command = format!(
        "same eval ati --trials {} --virtual-trials {} --seed {}",
        args.trials, args.virtual_trials, args.seed
    );
    let meta = phantoms.meta(command, args.report.as_ref(), start)?;
    let md = report::document(&run, &protocol, &meta);
    phantoms::publish(&md, args.report.as_deref())?;
    Ok(ExitCode::SUCCESS)
}
