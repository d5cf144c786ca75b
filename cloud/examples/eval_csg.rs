//! Grounds an evaluation set with the retrieval stage and scores it.
//!
//! ```text
//! SAME_MODELS_DIR=... cargo run --release -p same-cloud --example eval_csg -- \
//!     ../shared/eval/csg-dev.jsonl dense|lexical PRED.jsonl
//! ```
//!
//! Writes the predictions in the `same ground` line format and prints the reference scorer's
//! metrics, overall and by source. The dense retriever's embedding matrix is cached under
//! `~/.cache/same/index`.

use std::error::Error;
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};
use std::time::Instant;

use same_cloud::db::{DEFAULT_DB_PATH, Database};
use same_cloud::embed::MiniLm;
use same_cloud::eval::{GroupBy, ScoreOptions, read_gold, read_predictions, score_report};
use same_cloud::ground::Grounder;
use same_cloud::ground::jsonl::ground_jsonl;
use same_cloud::index::CacheLocation;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [gold, retriever, out] = args.as_slice() else {
        return Err("usage: eval_csg GOLD.jsonl dense|lexical PRED.jsonl".into());
    };
    let db = Database::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_DB_PATH))?;
    let units = db.units().to_vec();
    let start = Instant::now();
    let grounder = match retriever.as_str() {
        "dense" => {
            let models = std::env::var_os("SAME_MODELS_DIR")
                .map(PathBuf::from)
                .ok_or("set SAME_MODELS_DIR to the fetched models")?;
            let embedder = MiniLm::load(&models.join("minilm"))?;
            Grounder::dense(units, embedder, &CacheLocation::Default)?
        }
        "lexical" => Grounder::lexical(units),
        other => return Err(format!("unknown retriever `{other}`").into()),
    };
    eprintln!("index ready in {:.1} s", start.elapsed().as_secs_f64());
    let start = Instant::now();
    let summary = ground_jsonl(
        &grounder,
        BufReader::new(File::open(gold)?),
        BufWriter::new(File::create(out)?),
    )?;
    eprintln!(
        "grounded {} items ({} failed) in {:.1} s",
        summary.grounded,
        summary.failed,
        start.elapsed().as_secs_f64()
    );
    let golds = read_gold(Path::new(gold))?;
    let preds = read_predictions(Path::new(out))?;
    for (key, s) in score_report(
        &golds,
        &preds,
        ScoreOptions::default(),
        Some(GroupBy::Source),
    ) {
        println!("[{key}] {}", s.summary());
    }
    Ok(())
}
