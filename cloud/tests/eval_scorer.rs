//! The Rust CSG metrics agree with the reference scorer `shared/eval/score_csg.py` on a fixed,
//! synthetic gold and prediction file, for every option.

use std::path::{Path, PathBuf};
use std::process::Command;

use same_cloud::eval::{GroupBy, ScoreOptions, read_gold, read_predictions, score_report};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// `shared/eval/score_csg.py`, beside the workspace (`SAME_SHARED_DIR` overrides).
fn scorer() -> Option<PathBuf> {
    let shared = std::env::var_os("SAME_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    same_schemas::local::require(
        shared.join("eval/score_csg.py"),
        same_schemas::local::SHARED,
    )
}

fn python_scores(script: &Path, args: &[&str]) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(script)
        .arg(data("csg_fixture_gold.jsonl"))
        .arg(data("csg_fixture_pred.jsonl"))
        .arg("--json")
        .args(args)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("scorer JSON")
}

/// Every number of `a` equals that of `b` (floats to 1e-12: summation order may differ).
fn assert_same(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            let keys = |m: &serde_json::Map<String, serde_json::Value>| {
                m.keys().cloned().collect::<std::collections::BTreeSet<_>>()
            };
            assert_eq!(keys(x), keys(y), "keys at {at}");
            for (k, v) in x {
                assert_same(v, &y[k], &format!("{at}.{k}"));
            }
        }
        (serde_json::Value::Number(x), serde_json::Value::Number(y)) => {
            let (x, y) = (x.as_f64().expect("number"), y.as_f64().expect("number"));
            assert!((x - y).abs() < 1e-12, "{at}: rust {x} vs python {y}");
        }
        _ => assert_eq!(a, b, "at {at}"),
    }
}

#[test]
fn metrics_match_the_reference_scorer() {
    let Some(script) = scorer() else {
        return;
    };
    let golds = read_gold(&data("csg_fixture_gold.jsonl")).expect("gold");
    let preds = read_predictions(&data("csg_fixture_pred.jsonl")).expect("predictions");
    let cases: [(&[&str], ScoreOptions, Option<GroupBy>); 5] = [
        (&[], ScoreOptions::default(), None),
        (
            &["--k", "3"],
            ScoreOptions {
                k: Some(3),
                strict: false,
            },
            None,
        ),
        (
            &["--strict"],
            ScoreOptions {
                k: None,
                strict: true,
            },
            None,
        ),
        (
            &["--by", "source"],
            ScoreOptions::default(),
            Some(GroupBy::Source),
        ),
        (
            &["--k", "1", "--strict", "--by", "label_confidence"],
            ScoreOptions {
                k: Some(1),
                strict: true,
            },
            Some(GroupBy::LabelConfidence),
        ),
    ];
    for (args, opts, by) in cases {
        let expected = python_scores(&script, args);
        let ours = serde_json::to_value(score_report(&golds, &preds, opts, by)).expect("json");
        assert_same(&ours, &expected, &format!("{args:?}"));
    }
}
