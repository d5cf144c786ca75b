//! `same ground "TEXT"` or `same ground --input FILE.jsonl --out OUT.jsonl`: CSG, offline.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write as _};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use same_cloud::db::Database;
use same_cloud::embed::MiniLm;
use same_cloud::ground::{Grounder, jsonl};
use same_cloud::index::CacheLocation;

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

/// The grounder of a method, over the committed database or `db`.
/// A grounder and the assets it was built from, for the envelopes of what it publishes.
pub struct LoadedGrounder {
    pub grounder: Grounder,
    pub assets: Vec<same_schemas::AssetRef>,
}

pub fn load_grounder(
    method: Method,
    db: Option<&PathBuf>,
    models_dir: Option<PathBuf>,
) -> anyhow::Result<LoadedGrounder> {
    let db = match db {
        Some(path) => Database::load(path)?,
        None => Database::committed()?,
    };
    let assets = vec![db_asset(&db)?];
    let units = db.units().to_vec();
    let grounder = match method {
        Method::Lexical => Grounder::lexical(units),
        Method::Dense => {
            let dir = models_dir.unwrap_or_else(models::default_dir);
            anyhow::ensure!(
                models::missing(&dir).iter().all(|m| *m != "minilm"),
                "the MiniLM model is missing from {}: run `same models fetch`",
                dir.display()
            );
            let embedder = MiniLm::load(&dir.join("minilm"))?;
            Grounder::dense(units, embedder, &CacheLocation::Default)?
        }
    };
    Ok(LoadedGrounder { grounder, assets })
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let grounder = load_grounder(args.method, args.db.as_ref(), args.models_dir.clone())?.grounder;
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
