//! `same eval <stage>`: offline evaluations against labelled sets. Each stage is one variant
//! of [`EvalCommand`]; the evaluation logic lives in the stage's crate, this file only parses
//! options and writes files.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use same_cloud::db::Database;
use same_cloud::eval::read_gold;
use same_cloud::eval::report::{EvalAssets, evaluate, markdown};
use same_cloud::eval::systems::SystemKind;
use same_cloud::llm::{LlmBudget, LlmConfig};

/// Options of `same eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: EvalCommand,
}

/// The stages that can be evaluated.
#[derive(Debug, clap::Subcommand)]
pub enum EvalCommand {
    /// Clinical semantics grounding against a labelled complaint set.
    Csg(CsgArgs),
    /// Actionable target initialization, simulated on the ICRP phantoms and virtual subjects.
    Ati(super::eval_ati::AtiArgs),
    /// Anatomical representation instantiation against the ICRP phantoms (leave-one-out)
    /// and held-out virtual subjects, with the paper's four baselines.
    Ari(super::eval_ari::AriArgs),
}

/// The systems `same eval csg` can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CsgSystem {
    /// BM25 over the semantic database.
    Lexical,
    /// The LLM choosing among the whole organ whitelist, without retrieval.
    LlmOnly,
    /// MiniLM retrieval and aggregation.
    Retrieval,
    /// Retrieval refined by the LLM.
    RetrievalLlm,
    /// Retrieval over the database rebuilt without the curated table.
    RetrievalNoCurated,
}

impl From<CsgSystem> for SystemKind {
    fn from(s: CsgSystem) -> Self {
        match s {
            CsgSystem::Lexical => Self::Lexical,
            CsgSystem::LlmOnly => Self::LlmOnly,
            CsgSystem::Retrieval => Self::Retrieval,
            CsgSystem::RetrievalLlm => Self::RetrievalLlm,
            CsgSystem::RetrievalNoCurated => Self::RetrievalNoCurated,
        }
    }
}

/// Options of `same eval csg`.
#[derive(Debug, clap::Args)]
pub struct CsgArgs {
    /// The labelled set (JSONL, the format of `../shared/eval/csg-dev.jsonl`).
    #[arg(long)]
    pub set: PathBuf,
    /// Systems to run (default: all five).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub systems: Vec<CsgSystem>,
    /// Only the first N items (a smoke run).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Only every N-th item (items 1, N+1, 2N+1, ...): a fixed subsample, chosen by position
    /// alone.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// The LLM's time budget per item, in seconds. Longer than the serving budget, so that
    /// scores do not depend on the machine's load; the timings are reported separately.
    #[arg(long, default_value_t = 120)]
    pub llm_time_budget_s: u64,
    /// Write the Markdown tables to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write each system's predictions (`same ground` line format) into this folder.
    #[arg(long)]
    pub predictions: Option<PathBuf>,
    /// The semantic sources folder (to rebuild the database without the curated table).
    #[arg(long, default_value = "../shared/data/semantic")]
    pub semantic: PathBuf,
    /// Models directory (default `$SAME_MODELS_DIR`, else `~/.cache/same/models`).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
    /// Print the scores as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `2` -> `2nd`, `3` -> `3rd`, `11` -> `11th`.
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.command {
        EvalCommand::Csg(a) => run_csg(a),
        EvalCommand::Ati(a) => super::eval_ati::run(a),
        EvalCommand::Ari(a) => super::eval_ari::run_ari(a),
    }
}

fn run_csg(args: &CsgArgs) -> anyhow::Result<ExitCode> {
    let mut items: Vec<_> = read_gold(&args.set)?
        .into_iter()
        .step_by(args.every.max(1))
        .collect();
    if let Some(n) = args.limit {
        items.truncate(n);
    }
    let systems: Vec<SystemKind> = if args.systems.is_empty() {
        vec![
            SystemKind::Lexical,
            SystemKind::LlmOnly,
            SystemKind::Retrieval,
            SystemKind::RetrievalLlm,
            SystemKind::RetrievalNoCurated,
        ]
    } else {
        args.systems.iter().map(|&s| s.into()).collect()
    };
    let dir = args
        .models_dir
        .clone()
        .unwrap_or_else(same_schemas::local::models_dir);
    let assets = EvalAssets {
        database: Database::committed()?,
        minilm: dir.join("minilm"),
        llm: LlmConfig {
            budget: LlmBudget {
                max_time: Duration::from_secs(args.llm_time_budget_s),
                ..LlmBudget::default()
            },
            ..LlmConfig::smollm2(&dir)
        },
        semantic: args.semantic.clone(),
    };
    let bar = super::progress::bar(
        (systems.len() * items.len()) as u64,
        "grounding the evaluation items",
    );
    let (runs, info) = evaluate(&assets, &systems, &items, &mut || bar.inc(1))?;
    bar.finish_and_clear();
    if let Some(folder) = &args.predictions {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("creating {}", folder.display()))?;
        for r in &runs {
            let path = folder.join(format!("{:?}.jsonl", r.system).to_lowercase());
            let mut text = String::new();
            for l in &r.lines {
                text.push_str(&serde_json::to_string(l)?);
                text.push('\n');
            }
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&runs)?);
    }
    let selection = match args.every {
        0 | 1 => String::new(),
        n => format!(" (every {} item, from the first)", ordinal(n)),
    };
    let set = args.set.display().to_string();
    let md = markdown(&set, &selection, items.len(), &runs, &info);
    print!("{md}");
    if let Some(path) = &args.report {
        std::fs::write(path, &md).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
