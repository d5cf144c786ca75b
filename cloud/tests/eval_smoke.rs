//! A smoke run of the CSG evaluation (`same eval csg`'s library side) on the first items of
//! the development set, over a slice of the committed database so that it embeds in seconds.
//! The full evaluation runs from the CLI; its tables are in `docs/results/csg.md`.
//!
//! Needs the fetched models and `../shared/eval/csg-dev.jsonl`; skipped with a message when
//! either is absent.

mod common;

use std::path::Path;

use same_cloud::db::Database;
use same_cloud::eval::read_gold;
use same_cloud::eval::report::{EvalAssets, evaluate, markdown};
use same_cloud::eval::systems::SystemKind;
use same_cloud::llm::LlmConfig;

#[test]
fn the_systems_run_and_score_a_few_dev_items() {
    let (Some(minilm), Some(root)) = (common::model_dir(), common::llm_models_root()) else {
        return;
    };
    let Some(set) = common::shared("eval/csg-dev.jsonl") else {
        return;
    };
    let items: Vec<_> = read_gold(&set)
        .expect("dev set")
        .into_iter()
        .take(3)
        .collect();
    let units = Database::committed()
        .expect("committed database")
        .units()
        .iter()
        .step_by(40)
        .cloned()
        .collect();
    let assets = EvalAssets {
        database: Database::new(units),
        minilm,
        llm: LlmConfig::smollm2(&root),
        semantic: Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/semantic"),
    };
    let systems = [
        SystemKind::Lexical,
        SystemKind::Retrieval,
        SystemKind::RetrievalLlm,
    ];
    let (runs, info) = evaluate(&assets, &systems, &items, &mut || {}).expect("evaluated");
    assert_eq!(runs.len(), systems.len());
    for r in &runs {
        let all = &r.scores["all"];
        assert_eq!(all.n, 3);
        assert_eq!(all.missing_predictions, 0);
        for x in [
            all.organ.micro_f1,
            all.location.micro_f1,
            all.primary_top1_accuracy,
        ] {
            assert!((0.0..=1.0).contains(&x));
        }
        assert_eq!(r.timings.per_item_ms.len(), 3);
        assert_eq!(r.lines.len(), 3);
    }
    let llm = &runs[2].timings;
    assert_eq!(
        llm.prefill_ms.len() + llm.llm_fallbacks,
        3,
        "each item answered or fell back"
    );
    let md = markdown("csg-dev.jsonl", "", items.len(), &runs, &info);
    assert!(md.contains("| retrieval + LLM |") && md.contains(&info.db_sha256));
}
