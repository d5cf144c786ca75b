//! `same eval ati`: the simulated ATI evaluation (`same_edge::ati::eval`) on the ICRP 110
//! phantoms and their held-out virtual subjects; writes `docs/results/ati.md`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use same_edge::ari::instantiate::PRIOR_V2_MANIFEST;
use same_edge::ari::prior::sha256_hex;
use same_edge::ati::eval::cohort;
use same_edge::ati::eval::report::DocumentMeta;
use same_edge::ati::eval::{Protocol, report};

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
    let icrp = args.data.join("icrp110");
    let t = Instant::now();
    eprintln!("importing {} (ICRP AM, AF)", icrp.display());
    let reals = cohort::load_icrp(&icrp)?;
    let import_s = t.elapsed().as_secs_f64();
    let run = cohort::run(&reals, &protocol, |step| eprintln!("{step}"))?;
    let total_s = start.elapsed().as_secs_f64();

    let mut data = Vec::new();
    for name in ["AM.nii.gz", "AF.nii.gz", "labels.tsv"] {
        let p = icrp.join(name);
        let bytes = std::fs::read(&p).with_context(|| format!("{}", p.display()))?;
        data.push((format!("icrp110/{name}"), sha256_hex(&bytes)));
    }
    let manifest: serde_json::Value = serde_json::from_str(PRIOR_V2_MANIFEST)?;
    let meta = DocumentMeta {
        command: format!(
            "same eval ati --trials {} --virtual-trials {} --seed {}{}",
            args.trials,
            args.virtual_trials,
            args.seed,
            args.report
                .as_ref()
                .map(|p| format!(" --report {}", p.display()))
                .unwrap_or_default()
        ),
        data,
        committed_prior_sha256: manifest["sha256"].as_str().unwrap_or("?").to_owned(),
        import_s,
        total_s,
    };
    let md = report::document(&run, &protocol, &meta);
    print!("{md}");
    if let Some(path) = &args.report {
        std::fs::write(path, &md).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
