//! Quality floors of CSG, as regression guards (not targets: the targets and the measured
//! results are in `docs/results/csg.md`). On a fixed subset of the development set (every
//! 3rd item of `../shared/eval/csg-dev.jsonl`, 51 items), with the committed database and the
//! fetched MiniLM model, the default dense grounding must beat the BM25 baseline on organ
//! micro-F1 and reach 90 % of its documented organ micro-F1 on that subset.
//!
//! Needs the fetched models and `../shared` (fails under CI without them). The database's
//! embeddings come from the default index cache (`~/.cache/same/index`), which `.ci/run`
//! fills in its own step before the tests.

mod common;

use same_cloud::db::Database;
use same_cloud::eval::read_gold;
use same_cloud::eval::report::{EvalAssets, evaluate};
use same_cloud::eval::systems::SystemKind;
use same_cloud::llm::LlmConfig;

/// Organ micro-F1 of retrieval (MiniLM) on every 3rd dev item, `docs/results/csg.md`.
const DOCUMENTED_DENSE_ORGAN_MICRO_F1: f64 = 0.605;

#[test]
fn dense_grounding_beats_bm25_and_holds_its_documented_organ_f1() {
    let (Some(minilm), Some(set)) = (common::model_dir(), common::shared("eval/csg-dev.jsonl"))
    else {
        return;
    };
    let items: Vec<_> = read_gold(&set)
        .expect("dev set")
        .into_iter()
        .step_by(3)
        .collect();
    assert_eq!(items.len(), 51, "the documented subset");
    let assets = EvalAssets {
        database: Database::committed().expect("committed database"),
        llm: LlmConfig::smollm2(minilm.parent().expect("models dir")),
        minilm,
        semantic: set.parent().expect("eval dir").join("../data/semantic"),
    };
    let (runs, info) = evaluate(
        &assets,
        &[SystemKind::Lexical, SystemKind::Retrieval],
        &items,
        &mut || {},
    )
    .expect("evaluate");
    let f1 = |i: usize| runs[i].scores["all"].organ.micro_f1;
    let (bm25, dense) = (f1(0), f1(1));
    println!(
        "organ micro-F1 on {} items: dense {dense:.3}, BM25 {bm25:.3} (database {}, set-up {:.1} s)",
        items.len(),
        info.db_sha256,
        info.setup_s
    );
    assert!(
        dense > bm25,
        "dense grounding ({dense:.3}) must beat BM25 ({bm25:.3}) on organ micro-F1"
    );
    let floor = 0.9 * DOCUMENTED_DENSE_ORGAN_MICRO_F1;
    assert!(
        dense >= floor,
        "dense organ micro-F1 {dense:.3} is under the floor {floor:.3} (90 % of the documented {DOCUMENTED_DENSE_ORGAN_MICRO_F1})"
    );
}
