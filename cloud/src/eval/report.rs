//! The CSG evaluation: builds each system's grounder from the assets, runs the systems over a
//! labelled set and writes the results as a Markdown report.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use super::systems::{Answerer, SystemKind, SystemRun, beats, run_system};
use super::{GoldItem, Scores};
use crate::db::{self, BuildOptions, Database};
use crate::embed::MiniLm;
use crate::ground::{FusionParams, Grounder};
use crate::index::CacheLocation;
use crate::llm::{LlmConfig, LocalLlm, Refiner};
use same_schemas::stats::quantile;

/// An error setting up a system.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("semantic database: {0}")]
    Db(String),
    #[error("embedder: {0}")]
    Embed(String),
    #[error("grounder: {0}")]
    Ground(String),
    #[error("LLM: {0}")]
    Llm(String),
}

/// What the systems are built from.
#[derive(Debug, Clone)]
pub struct EvalAssets {
    /// The database of the main systems (the committed one).
    pub database: Database,
    /// The MiniLM model directory.
    pub minilm: PathBuf,
    /// The LLM.
    pub llm: LlmConfig,
    /// The semantic sources (`shared/data/semantic`), to rebuild the database without the
    /// curated table.
    pub semantic: PathBuf,
}

/// The asset hashes and set-up times of a run.
#[derive(Debug, Clone, Default)]
pub struct RunInfo {
    pub db_sha256: String,
    pub db_units: usize,
    pub db_no_curated_sha256: Option<String>,
    pub db_no_curated_units: Option<usize>,
    pub minilm_digest: String,
    pub llm_name: Option<String>,
    pub llm_sha256: Option<String>,
    /// Seconds spent loading models and indexes (not counted in the per-item timings).
    pub setup_s: f64,
}

/// Runs `systems` over `items`, calling `progress` once per item and system answered.
pub fn evaluate(
    assets: &EvalAssets,
    systems: &[SystemKind],
    items: &[GoldItem],
    progress: &mut dyn FnMut(),
) -> Result<(Vec<SystemRun>, RunInfo), SetupError> {
    let started = Instant::now();
    let db_err = |e: &dyn std::fmt::Display| SetupError::Db(e.to_string());
    let mut info = RunInfo {
        db_sha256: assets.database.digest().map_err(|e| db_err(&e))?.sha256,
        db_units: assets.database.units().len(),
        ..RunInfo::default()
    };
    let needs_llm = systems
        .iter()
        .any(|s| matches!(s, SystemKind::LlmOnly | SystemKind::RetrievalLlm));
    let refiner = if needs_llm {
        let llm = LocalLlm::load(&assets.llm).map_err(|e| SetupError::Llm(e.to_string()))?;
        info.llm_name = Some(llm.name().to_owned());
        info.llm_sha256 = Some(llm.sha256().to_owned());
        Some(Arc::new(
            Refiner::new(llm).map_err(|e| SetupError::Llm(e.to_string()))?,
        ))
    } else {
        None
    };
    let dense = |units| -> Result<Grounder, SetupError> {
        let embedder =
            MiniLm::load(&assets.minilm).map_err(|e| SetupError::Embed(e.to_string()))?;
        Grounder::dense(units, embedder, &CacheLocation::Default)
            .map_err(|e| SetupError::Ground(e.to_string()))
    };
    info.minilm_digest = MiniLm::load(&assets.minilm)
        .map_err(|e| SetupError::Embed(e.to_string()))?
        .digest()
        .to_owned();
    let mut grounders: Vec<(SystemKind, Grounder)> = Vec::new();
    for &s in systems {
        let units = assets.database.units().to_vec();
        let g = match s {
            SystemKind::Lexical => Grounder::lexical(units),
            SystemKind::Retrieval => dense(units)?,
            SystemKind::RetrievalLlm => {
                let r = refiner
                    .clone()
                    .ok_or_else(|| SetupError::Llm("not loaded".into()))?;
                dense(units)?.with_llm(r, FusionParams::default())
            }
            SystemKind::RetrievalNoCurated => {
                let built = db::build(
                    &assets.semantic,
                    &BuildOptions::default().with_curated(false),
                )
                .map_err(|e| db_err(&e))?;
                info.db_no_curated_sha256 =
                    Some(built.database.digest().map_err(|e| db_err(&e))?.sha256);
                info.db_no_curated_units = Some(built.database.units().len());
                dense(built.database.units().to_vec())?
            }
            SystemKind::LlmOnly => continue,
        };
        grounders.push((s, g));
    }
    info.setup_s = started.elapsed().as_secs_f64();
    let mut runs = Vec::new();
    for &s in systems {
        let run = match (s, &refiner) {
            (SystemKind::LlmOnly, Some(r)) => run_system(s, Answerer::LlmOnly(r), items, progress),
            _ => match grounders.iter().find(|(k, _)| *k == s) {
                Some((_, g)) => run_system(s, Answerer::Grounder(g), items, progress),
                None => continue,
            },
        };
        runs.push(run);
    }
    Ok((runs, info))
}

/// Whether retrieval + LLM beats retrieval alone on organ and location F1 (both macro and
/// micro): the rule that decides whether the LLM is on by default. `None` when either did
/// not run.
pub fn llm_wins(runs: &[SystemRun]) -> Option<bool> {
    let find = |k| runs.iter().find(|r| r.system == k);
    Some(beats(
        find(SystemKind::RetrievalLlm)?,
        find(SystemKind::Retrieval)?,
    ))
}

fn row(name: &str, s: &Scores, p50: Option<f64>) -> String {
    format!(
        "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {} |\n",
        s.organ.macro_f1,
        s.organ.micro_f1,
        s.location.macro_f1,
        s.location.micro_f1,
        s.primary_top1_accuracy,
        s.primary_top3_recall,
        s.overgeneration_rate,
        s.mean_predicted_organs,
        s.task_accuracy,
        p50.map_or("–".into(), |v| format!("{v:.0}")),
    )
}

const HEADER: &str = "| system | organ macro-F1 | organ micro-F1 | location macro-F1 | location micro-F1 | top-1 | top-3 | overgen. | organs/item | task acc. | p50 ms/item |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";

/// The Markdown tables of `runs`: overall, then by source.
pub fn tables(runs: &[SystemRun]) -> String {
    let mut s = String::from(HEADER);
    for r in runs {
        if let Some(all) = r.scores.get("all") {
            s.push_str(&row(
                r.system.as_str(),
                all,
                quantile(&r.timings.per_item_ms, 0.5),
            ));
        }
    }
    let groups: Vec<&String> = runs
        .first()
        .map(|r| r.scores.keys().filter(|k| *k != "all").collect())
        .unwrap_or_default();
    for g in groups {
        let n = runs
            .first()
            .and_then(|r| r.scores.get(g))
            .map_or(0, |s| s.n);
        let _ = write!(s, "\n**{g}** ({n} items)\n\n{HEADER}");
        for r in runs {
            if let Some(sc) = r.scores.get(g) {
                s.push_str(&row(r.system.as_str(), sc, None));
            }
        }
    }
    s
}

/// The LLM timing lines of `runs` (prefill and decode p50/p90, prompt tokens, fallbacks).
pub fn llm_timings(runs: &[SystemRun]) -> String {
    let mut s = String::from(
        "| system | items | prefill p50 ms | prefill p90 ms | decode p50 ms | decode p90 ms | prompt tokens p50 | total p50 ms | fallbacks | failed |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in runs {
        let t = &r.timings;
        let f = |v: Option<f64>| v.map_or("–".into(), |x| format!("{x:.0}"));
        let tokens: Vec<f64> = t.prompt_tokens.iter().map(|&x| x as f64).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.system.as_str(),
            t.per_item_ms.len(),
            f(quantile(&t.prefill_ms, 0.5)),
            f(quantile(&t.prefill_ms, 0.9)),
            f(quantile(&t.decode_ms, 0.5)),
            f(quantile(&t.decode_ms, 0.9)),
            f(quantile(&tokens, 0.5)),
            f(quantile(&t.per_item_ms, 0.5)),
            t.llm_fallbacks,
            t.failed
        );
    }
    s
}

/// The report of a run: the assets, the score tables, the LLM timings and whether the LLM
/// beats retrieval alone.
pub fn markdown(
    set: &str,
    selection: &str,
    items: usize,
    runs: &[SystemRun],
    info: &RunInfo,
) -> String {
    let mut md = format!(
        "{items} items of `{set}`{selection}; database sha256 `{}` ({} units){}; MiniLM `{}`{}; set-up {:.1} s.\n\n",
        info.db_sha256,
        info.db_units,
        info.db_no_curated_sha256
            .as_ref()
            .map(|h| format!(
                ", without the curated table `{h}` ({} units)",
                info.db_no_curated_units.unwrap_or_default()
            ))
            .unwrap_or_default(),
        info.minilm_digest,
        info.llm_sha256
            .as_ref()
            .map(|h| format!(
                "; LLM {} sha256 `{h}`",
                info.llm_name.as_deref().unwrap_or_default()
            ))
            .unwrap_or_default(),
        info.setup_s,
    );
    md.push_str(&tables(runs));
    md.push('\n');
    md.push_str(&llm_timings(runs));
    match llm_wins(runs) {
        Some(true) => {
            md.push_str("\nRetrieval + LLM beats retrieval alone on organ and location F1 (macro and micro).\n");
        }
        Some(false) => md.push_str(
            "\nRetrieval + LLM does not beat retrieval alone on organ and location F1 (macro and micro).\n",
        ),
        None => {}
    }
    md
}
