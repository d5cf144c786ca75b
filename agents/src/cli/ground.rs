//! `same ground "TEXT"` or `same ground --input FILE.jsonl --out OUT.jsonl`: CSG, offline.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write as _};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context as _;
use same_cloud::db::Database;
use same_cloud::embed::MiniLm;
use same_cloud::ground::{FusionParams, Grounder, jsonl};
use same_cloud::index::CacheLocation;
use same_cloud::llm::{LlmConfig, LocalLlm, Refiner};

use crate::models;

/// Options of `same ground`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The complaint text.
    #[arg(required_unless_present = "input", conflicts_with = "input")]
    pub text: Option<String>,
    /// A JSONL file of `{"id","text"}` lines.
    #[arg(long, requires = "out")]
    pub input: Option<PathBuf>,
    /// Output JSONL file (with `--input`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Retrieval method.
    #[arg(long, value_enum, default_value_t = Method::Dense)]
    pub method: Method,
    /// Print the grounding as JSON.
    #[arg(long)]
    pub json: bool,
    /// Refine retrieval with the local LLM (SmolLM2). Off by default: on the development set
    /// it does not beat retrieval alone (docs/results/csg.md).
    #[arg(long, value_enum, default_value_t = LlmSwitch::DEFAULT)]
    pub llm: LlmSwitch,
    /// Semantic database file (default: the committed one, compiled in).
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Models directory (default `$SAME_MODELS_DIR`, else `~/.cache/same/models`).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
}

/// The retrievers `same ground` offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// MiniLM embeddings, exact search.
    Dense,
    /// BM25 over the same units (the lexical baseline).
    Lexical,
}

/// Whether the local LLM refines retrieval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LlmSwitch {
    On,
    Off,
}

impl LlmSwitch {
    /// The default of every verb that grounds: off, because retrieval + LLM does not beat
    /// retrieval alone on the development set (docs/results/csg.md).
    pub const DEFAULT: Self = Self::Off;
}

/// A grounder and the assets it was built from, for the envelopes of what it publishes.
pub struct LoadedGrounder {
    pub grounder: Grounder,
    pub assets: Vec<same_schemas::AssetRef>,
}

impl std::fmt::Debug for LoadedGrounder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedGrounder")
            .field("assets", &self.assets)
            .finish_non_exhaustive()
    }
}

/// The grounder of a method, over the committed database or `db`, with the LLM as
/// [`LlmSwitch::DEFAULT`] says.
pub fn load_grounder(
    method: Method,
    db: Option<&PathBuf>,
    models_dir: Option<PathBuf>,
) -> anyhow::Result<LoadedGrounder> {
    load_grounder_with(method, db, models_dir, LlmSwitch::DEFAULT)
}

/// The grounder of a method, over the committed database or `db`, with or without the LLM.
pub fn load_grounder_with(
    method: Method,
    db: Option<&PathBuf>,
    models_dir: Option<PathBuf>,
    llm: LlmSwitch,
) -> anyhow::Result<LoadedGrounder> {
    let db = match db {
        Some(path) => Database::load(path)?,
        None => Database::committed()?,
    };
    let mut assets = vec![db_asset(&db)?];
    let units = db.units().to_vec();
    let dir = models_dir.unwrap_or_else(same_schemas::local::models_dir);
    let grounder = match method {
        Method::Lexical => Grounder::lexical(units),
        Method::Dense => {
            anyhow::ensure!(
                models::missing(&dir).iter().all(|m| *m != "minilm"),
                "the MiniLM model is missing from {}: run `same models fetch`",
                dir.display()
            );
            let embedder = MiniLm::load(&dir.join("minilm"))?;
            // The embedder is an asset of every dense target (and how `same audit` knows
            // the recording was grounded densely): its digest over the model folder's files.
            assets.push(same_schemas::AssetRef {
                kind: same_schemas::AssetKind::Model,
                name: "all-minilm-l6-v2".into(),
                version: "1".into(),
                sha256: embedder.digest().to_owned(),
            });
            Grounder::dense(units, embedder, &CacheLocation::Default)?
        }
    };
    let grounder = match llm {
        LlmSwitch::Off => grounder,
        LlmSwitch::On => {
            anyhow::ensure!(
                models::missing(&dir).iter().all(|m| *m != "smollm2"),
                "the SmolLM2 model is missing from {}: run `same models fetch`",
                dir.display()
            );
            let config = LlmConfig::smollm2(&dir);
            let model = LocalLlm::load(&config)?;
            assets.push(same_schemas::AssetRef {
                kind: same_schemas::AssetKind::Model,
                name: config
                    .gguf
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_lowercase())
                    .unwrap_or_default(),
                version: "1".into(),
                sha256: model.sha256().to_owned(),
            });
            grounder.with_llm(Arc::new(Refiner::new(model)?), FusionParams::default())
        }
    };
    Ok(LoadedGrounder { grounder, assets })
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let grounder = load_grounder_with(
        args.method,
        args.db.as_ref(),
        args.models_dir.clone(),
        args.llm,
    )?
    .grounder;
    if let (Some(input), Some(out)) = (&args.input, &args.out) {
        let reader = BufReader::new(
            File::open(input).with_context(|| format!("opening {}", input.display()))?,
        );
        let mut writer = BufWriter::new(
            File::create(out).with_context(|| format!("creating {}", out.display()))?,
        );
        jsonl::ground_jsonl(&grounder, reader, &mut writer)?;
        writer.flush()?;
        return Ok(ExitCode::SUCCESS);
    }
    let text = args.text.as_deref().unwrap_or_default();
    let g = grounder.ground(text)?;
    if args.json {
        let value = serde_json::json!({
            "primary": g.primary,
            "secondary": g.secondary,
            "evidence": g.evidence,
            "low_confidence": g.low_confidence,
            "task_cue": g.task_cue,
            "method": g.method,
            "llm": g.llm.as_ref().map(|r| serde_json::json!({
                "model": r.model,
                "output": r.output,
                "prompt_tokens": r.prompt_tokens,
                "prefill_ms": r.prefill_ms,
                "decode_ms": r.decode_ms,
            })),
        });
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        for (i, t) in g.targets().enumerate() {
            let locations: Vec<String> = t
                .locations
                .iter()
                .map(|l| format!("{} {:.2}", l.location, l.score))
                .collect();
            println!(
                "{} {} ({}) confidence {:.2}: {}",
                if i == 0 { "primary  " } else { "secondary" },
                t.organ,
                t.task.as_str(),
                t.confidence,
                locations.join(", ")
            );
        }
        for e in g.evidence.iter().take(5) {
            println!(
                "  evidence {} {:.3} [{}] {}: {}",
                e.unit_id, e.score, e.source, e.organ, e.symptom
            );
        }
        if g.low_confidence {
            println!("  (low confidence)");
        }
        match (&g.method, &g.llm) {
            (_, Some(r)) => println!(
                "  LLM {}: {} (prompt {} tokens, prefill {:.0} ms, decode {:.0} ms)",
                r.model, r.output, r.prompt_tokens, r.prefill_ms, r.decode_ms
            ),
            (same_schemas::GroundingMethod::LlmFallback { reason }, None) => {
                println!("  LLM fell back to retrieval: {reason}");
            }
            _ => {}
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The semantic database as an asset reference (its file's content hash), for envelopes.
fn db_asset(db: &Database) -> anyhow::Result<same_schemas::AssetRef> {
    Ok(same_schemas::AssetRef {
        kind: same_schemas::AssetKind::SemanticDb,
        name: "semantic_db".into(),
        version: "1".into(),
        sha256: db.digest()?.sha256,
    })
}
