//! Times exact search over the committed database's embedding matrix, for the faiss
//! comparison of `tools/faiss_exact_bench.py` (which runs this binary and faiss on the same
//! vectors in one run).
//!
//! ```text
//! cargo run --profile bench -p same-cloud --example exact_search -- EXPORT.f32 QUERIES K REPEATS
//! ```
//!
//! Writes the matrix to `EXPORT.f32` (row-major little-endian `f32`), uses its first `QUERIES`
//! rows as the queries, runs the top-`K` search `REPEATS` times and prints one JSON line:
//! rows, dim, queries, k, the median and best seconds of one search of all queries, and the
//! top-1 row of each query.

use std::error::Error;
use std::time::Instant;

use same_cloud::db::Database;
use same_cloud::embed::{Embeddings, MiniLm};
use same_cloud::index::{CacheLocation, EmbeddingCache, ExactIndex, Search};

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [export, queries, k, repeats] = args.as_slice() else {
        return Err("usage: exact_search EXPORT.f32 QUERIES K REPEATS".into());
    };
    let (queries, k, repeats): (usize, usize, usize) =
        (queries.parse()?, k.parse()?, repeats.parse()?);
    let models = same_schemas::local::models_dir();
    let db = Database::committed()?;
    let embedder = MiniLm::load(&models.join("minilm"))?;
    let matrix = EmbeddingCache::load_or_build(&embedder, db.units(), &CacheLocation::Default)?
        .into_vectors();
    let bytes: Vec<u8> = matrix
        .as_slice()
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    std::fs::write(export, bytes)?;
    let dim = matrix.dim();
    let q = Embeddings::from_normalized(
        dim,
        matrix.as_slice()[..queries.min(matrix.len()) * dim].to_vec(),
    )?;
    let index = ExactIndex::new(matrix);
    let mut times = Vec::new();
    let mut top1 = Vec::new();
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let hits = index.search(&q, k)?;
        times.push(t.elapsed().as_secs_f64());
        top1 = hits
            .iter()
            .map(|h| h.first().map_or(0, |x| x.row))
            .collect();
    }
    times.sort_by(f64::total_cmp);
    let median_s = same_schemas::stats::quantile_sorted(&times, 0.5).ok_or("no repeats")?;
    println!(
        "{}",
        serde_json::json!({
            "rows": index.vectors().len(),
            "dim": dim,
            "queries": q.len(),
            "k": k,
            "median_s": median_s,
            "best_s": times[0],
            "top1": top1,
        })
    );
    Ok(())
}
