//! CSG benchmarks on the committed semantic database and the fetched models:
//!
//! - `ground/retrieval`: one complaint grounded by MiniLM retrieval and aggregation (target
//!   p50 < 50 ms);
//! - `ground/retrieval_llm`: the same, refined by SmolLM2 under the grammar (target p50 < 3 s);
//! - `index_build/embed_units`: embedding database units for the index, as units per second
//!   (the index build is this embedding plus a copy; exact search needs no training);
//! - `search/exact_k32`: exact top-32 search of the whole database for one query.
//!
//! The faiss comparison of exact search runs from `tools/faiss_exact_bench.py`, which times
//! both sides in one run. Needs the fetched models (`bash deploy/fetch-models.sh`).
//!
//! ```text
//! cargo bench -p same-cloud --bench csg
//! ```

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use same_cloud::db::Database;
use same_cloud::embed::MiniLm;
use same_cloud::ground::{FusionParams, Grounder};
use same_cloud::index::{CacheLocation, EmbeddingCache, ExactIndex, Search, unit_text};
use same_cloud::llm::{LlmConfig, LocalLlm, Refiner};
use same_schemas::local::models_dir;

/// Complaints of the kinds CSG serves (written for the benchmark; not evaluation items).
const COMPLAINTS: [&str; 5] = [
    "Sharp pain under the right ribs after fatty meals, with nausea.",
    "Left flank pain radiating to the groin and blood in the urine.",
    "My calf is swollen, warm and painful since the long flight.",
    "Burning when passing urine and needing to go all the time.",
    "Short of breath on exertion with swollen ankles for three weeks.",
];

fn dense() -> Grounder {
    let db = Database::committed().expect("committed database");
    let embedder = MiniLm::load(&models_dir().join("minilm")).expect("MiniLM (fetch the models)");
    Grounder::dense(db.units().to_vec(), embedder, &CacheLocation::Default).expect("grounder")
}

fn ground(c: &mut Criterion) {
    let retrieval = dense();
    let mut group = c.benchmark_group("ground");
    let mut i = 0;
    group.bench_function("retrieval", |b| {
        b.iter(|| {
            i = (i + 1) % COMPLAINTS.len();
            black_box(retrieval.ground(COMPLAINTS[i]).expect("grounded"))
        })
    });
    let llm =
        LocalLlm::load(&LlmConfig::smollm2(&models_dir())).expect("SmolLM2 (fetch the models)");
    let refined = dense().with_llm(
        Arc::new(Refiner::new(llm).expect("refiner")),
        FusionParams::default(),
    );
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("retrieval_llm", |b| {
        b.iter(|| {
            i = (i + 1) % COMPLAINTS.len();
            black_box(refined.ground(COMPLAINTS[i]).expect("grounded"))
        })
    });
    group.finish();
}

fn index_build(c: &mut Criterion) {
    let db = Database::committed().expect("committed database");
    let embedder = MiniLm::load(&models_dir().join("minilm")).expect("MiniLM");
    let units: Vec<_> = db.units().iter().take(256).cloned().collect();
    let mut group = c.benchmark_group("index_build");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(30));
    group.throughput(Throughput::Elements(units.len() as u64));
    group.bench_function("embed_units", |b| {
        b.iter(|| {
            black_box(
                EmbeddingCache::load_or_build(&embedder, &units, &CacheLocation::Off)
                    .expect("embedded"),
            )
        })
    });
    group.finish();
}

fn search(c: &mut Criterion) {
    let db = Database::committed().expect("committed database");
    let embedder = MiniLm::load(&models_dir().join("minilm")).expect("MiniLM");
    let matrix = EmbeddingCache::load_or_build(&embedder, db.units(), &CacheLocation::Default)
        .expect("cached matrix");
    let query = embedder
        .embed(&[unit_text(&db.units()[0]).as_str()])
        .expect("query");
    let index = ExactIndex::new(matrix.into_vectors());
    c.bench_function("search/exact_k32", |b| {
        b.iter(|| black_box(index.search(&query, 32).expect("search")))
    });
}

criterion_group!(benches, ground, index_build, search);
criterion_main!(benches);
