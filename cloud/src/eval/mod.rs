//! CSG evaluation: the metrics of the reference scorer `shared/eval/score_csg.py`, computed
//! the same way (see `shared/eval/README.md` for their definitions).
//!
//! Organ- and location-level macro- and micro-F1, primary-organ top-1 accuracy and top-3
//! recall (either side counts as the primary when the gold lists both sides of a paired organ
//! first), the overgeneration rate, the mean number of predicted organs and task accuracy;
//! optionally keeping only the first `k` predicted organs, without key normalisation
//! (`strict`), and broken down by source, label confidence or task.

mod normalise;
pub mod report;
pub mod systems;

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufRead;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use normalise::{Normalised, normalise};

/// Paired organs: when the gold's first two organs are one pair, either counts as primary.
const PAIRS: [(&str, &str); 4] = [
    ("kidney_right", "kidney_left"),
    ("ovary_right", "ovary_left"),
    ("lung_right", "lung_left"),
    ("adrenal_gland_right", "adrenal_gland_left"),
];

/// An error reading an evaluation file.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} line {line}: {source}")]
    Json {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
}

/// One labelled item of an evaluation set.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct GoldItem {
    pub id: String,
    pub text: String,
    pub source: String,
    pub organs: Vec<String>,
    #[serde(default)]
    pub locations: BTreeMap<String, Vec<String>>,
    pub task: String,
    pub label_confidence: String,
}

/// One prediction, read as leniently as the reference scorer reads it: non-string organs
/// and non-list location values are ignored.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Prediction {
    pub organs: Vec<String>,
    pub locations: BTreeMap<String, Vec<String>>,
    pub task: Option<String>,
}

impl Prediction {
    fn from_json(v: &serde_json::Value) -> Self {
        let strings = |v: &serde_json::Value| -> Vec<String> {
            v.as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|x| x.as_str().map(str::to_owned))
                        .collect()
                })
                .unwrap_or_default()
        };
        let locations = v
            .get("locations")
            .and_then(|l| l.as_object())
            .map(|m| {
                m.iter()
                    .filter(|(_, ls)| ls.is_array())
                    .map(|(o, ls)| (o.clone(), strings(ls)))
                    .collect()
            })
            .unwrap_or_default();
        Self {
            organs: v.get("organs").map(strings).unwrap_or_default(),
            locations,
            task: v.get("task").and_then(|t| t.as_str()).map(str::to_owned),
        }
    }
}

/// Reads a gold file (one [`GoldItem`] per line; blank lines skipped).
pub fn read_gold(path: &Path) -> Result<Vec<GoldItem>, EvalError> {
    read_lines(path, serde_json::from_value)
}

/// Reads a prediction file into id → prediction (a later line for an id replaces an earlier
/// one, as in the reference scorer).
pub fn read_predictions(path: &Path) -> Result<BTreeMap<String, Prediction>, EvalError> {
    let rows = read_lines(path, |v: serde_json::Value| {
        let id = v
            .get("id")
            .and_then(|i| i.as_str())
            .map(str::to_owned)
            .ok_or_else(|| {
                <serde_json::Error as serde::de::Error>::custom("missing string `id`")
            })?;
        Ok((id, Prediction::from_json(&v)))
    })?;
    Ok(rows.into_iter().collect())
}

fn read_lines<T>(
    path: &Path,
    parse: impl Fn(serde_json::Value) -> Result<T, serde_json::Error>,
) -> Result<Vec<T>, EvalError> {
    let io = |source| EvalError::Io {
        path: path.to_owned(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut out = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(io)?;
        if line.trim().is_empty() {
            continue;
        }
        let json = |source| EvalError::Json {
            path: path.to_owned(),
            line: i + 1,
            source,
        };
        let v: serde_json::Value = serde_json::from_str(&line).map_err(json)?;
        out.push(parse(v).map_err(json)?);
    }
    Ok(out)
}

/// Precision/recall counts and F1 over one kind of class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct F1Scores {
    pub macro_f1: f64,
    pub micro_f1: f64,
    pub n_classes: usize,
    pub tp: usize,
    pub fp: usize,
    #[serde(rename = "fn")]
    pub fn_: usize,
}

/// The metrics of one set of items, named as in the reference scorer's `--json` output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    pub n: usize,
    pub missing_predictions: usize,
    pub organ: F1Scores,
    pub location: F1Scores,
    pub primary_top1_accuracy: f64,
    pub primary_top3_recall: f64,
    pub overgeneration_rate: f64,
    pub mean_predicted_organs: f64,
    pub task_accuracy: f64,
}

/// How predictions are scored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScoreOptions {
    /// Keep only the first `k` predicted organs (and their locations).
    pub k: Option<usize>,
    /// No key normalisation.
    pub strict: bool,
}

/// A breakdown of the items.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroupBy {
    /// The dataset: `source` up to its first `:`.
    Source,
    LabelConfidence,
    Task,
}

impl GroupBy {
    fn key(self, g: &GoldItem) -> String {
        match self {
            Self::Source => g.source.split(':').next().unwrap_or_default().to_owned(),
            Self::LabelConfidence => g.label_confidence.clone(),
            Self::Task => g.task.clone(),
        }
    }
}

fn f1(tp: usize, fp: usize, fn_: usize) -> f64 {
    let d = 2 * tp + fp + fn_;
    if d == 0 {
        0.0
    } else {
        (2 * tp) as f64 / d as f64
    }
}

fn prf(pairs: &[(BTreeSet<String>, BTreeSet<String>)]) -> F1Scores {
    let mut counts: BTreeMap<&str, [usize; 3]> = BTreeMap::new();
    for (g, p) in pairs {
        for c in g.intersection(p) {
            counts.entry(c).or_default()[0] += 1;
        }
        for c in p.difference(g) {
            counts.entry(c).or_default()[1] += 1;
        }
        for c in g.difference(p) {
            counts.entry(c).or_default()[2] += 1;
        }
    }
    let n = counts.len();
    let macro_f1 = if n == 0 {
        0.0
    } else {
        counts.values().map(|[t, p, f]| f1(*t, *p, *f)).sum::<f64>() / n as f64
    };
    let [tp, fp, fn_] = counts
        .values()
        .fold([0; 3], |a, c| [a[0] + c[0], a[1] + c[1], a[2] + c[2]]);
    F1Scores {
        macro_f1,
        micro_f1: f1(tp, fp, fn_),
        n_classes: n,
        tp,
        fp,
        fn_,
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// Scores `preds` (by id) against `golds`; a gold item without a prediction counts as an
/// empty prediction.
pub fn score(
    golds: &[GoldItem],
    preds: &BTreeMap<String, Prediction>,
    opts: ScoreOptions,
) -> Scores {
    let mut org_pairs = Vec::new();
    let mut loc_pairs = Vec::new();
    let (mut top1, mut top3, mut over, mut npred, mut task_ok, mut missing) = (0, 0, 0, 0, 0, 0);
    let empty = Prediction::default();
    for g in golds {
        let p = preds.get(&g.id).unwrap_or_else(|| {
            missing += 1;
            &empty
        });
        let gold = normalise(&g.organs, &g.locations, opts.strict);
        let pred = normalise(&p.organs, &p.locations, opts.strict);
        let mut po = pred.organs;
        if let Some(k) = opts.k.filter(|&k| k > 0) {
            po.truncate(k);
        }
        let go = gold.organs;
        let pairs = |organs: &[String], locs: &BTreeMap<String, Vec<String>>| -> BTreeSet<String> {
            organs
                .iter()
                .flat_map(|o| {
                    locs.get(o)
                        .into_iter()
                        .flatten()
                        .map(move |l| format!("{o}:{l}"))
                })
                .collect()
        };
        loc_pairs.push((pairs(&go, &gold.locations), pairs(&po, &pred.locations)));
        let gs: BTreeSet<String> = go.iter().cloned().collect();
        let ps: BTreeSet<String> = po.iter().cloned().collect();
        let mut ok1: BTreeSet<&str> = go.first().map(String::as_str).into_iter().collect();
        if let [a, b, ..] = go.as_slice()
            && a != b
            && PAIRS
                .iter()
                .any(|(x, y)| (a == x && b == y) || (a == y && b == x))
        {
            ok1.insert(b.as_str());
        }
        top1 += usize::from(po.first().is_some_and(|o| ok1.contains(o.as_str())));
        top3 += usize::from(po.iter().take(3).any(|o| ok1.contains(o.as_str())));
        over += ps.difference(&gs).count();
        npred += ps.len();
        task_ok += usize::from(p.task.as_deref() == Some(g.task.as_str()));
        org_pairs.push((gs, ps));
    }
    let n = golds.len();
    Scores {
        n,
        missing_predictions: missing,
        organ: prf(&org_pairs),
        location: prf(&loc_pairs),
        primary_top1_accuracy: ratio(top1, n),
        primary_top3_recall: ratio(top3, n),
        overgeneration_rate: ratio(over, npred),
        mean_predicted_organs: ratio(npred, n),
        task_accuracy: ratio(task_ok, n),
    }
}

/// Scores all items (`"all"`) and, with `by`, each group of them, as the reference scorer's
/// `--json --by` output.
pub fn score_report(
    golds: &[GoldItem],
    preds: &BTreeMap<String, Prediction>,
    opts: ScoreOptions,
    by: Option<GroupBy>,
) -> BTreeMap<String, Scores> {
    let mut out = BTreeMap::new();
    out.insert("all".to_owned(), score(golds, preds, opts));
    if let Some(by) = by {
        let mut groups: BTreeMap<String, Vec<GoldItem>> = BTreeMap::new();
        for g in golds {
            groups.entry(by.key(g)).or_default().push(g.clone());
        }
        for (key, gs) in groups {
            out.insert(key, score(&gs, preds, opts));
        }
    }
    out
}

impl Scores {
    /// One line, as the reference scorer prints it.
    pub fn summary(&self) -> String {
        format!(
            "n={} missing={} organ macroF1={:.3} microF1={:.3} | location macroF1={:.3} microF1={:.3} | top1={:.3} top3={:.3} overgen={:.3} task_acc={:.3}",
            self.n,
            self.missing_predictions,
            self.organ.macro_f1,
            self.organ.micro_f1,
            self.location.macro_f1,
            self.location.micro_f1,
            self.primary_top1_accuracy,
            self.primary_top3_recall,
            self.overgeneration_rate,
            self.task_accuracy
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gold(id: &str, organs: &[&str], locs: &[(&str, &[&str])], task: &str) -> GoldItem {
        GoldItem {
            id: id.into(),
            text: String::new(),
            source: "test:1".into(),
            organs: organs.iter().map(|s| (*s).to_owned()).collect(),
            locations: locs
                .iter()
                .map(|(o, ls)| {
                    (
                        (*o).to_owned(),
                        ls.iter().map(|s| (*s).to_owned()).collect(),
                    )
                })
                .collect(),
            task: task.into(),
            label_confidence: "high".into(),
        }
    }

    fn pred(organs: &[&str], locs: &[(&str, &[&str])], task: Option<&str>) -> Prediction {
        let g = gold("", organs, locs, "");
        Prediction {
            organs: g.organs,
            locations: g.locations,
            task: task.map(str::to_owned),
        }
    }

    #[test]
    fn hand_computed_metrics() {
        let golds = [
            gold(
                "a",
                &["kidney_right", "kidney_left"],
                &[("kidney_right", &["whole"]), ("kidney_left", &["whole"])],
                "localization",
            ),
            gold("b", &["liver"], &[("liver", &["whole"])], "screening"),
            gold(
                "c",
                &["heart"],
                &[("heart", &["left_ventricle"])],
                "standard_view",
            ),
        ];
        let mut preds = BTreeMap::new();
        preds.insert(
            "a".into(),
            pred(
                &["kidney_left", "ureter"],
                &[("kidney_left", &["whole"])],
                Some("localization"),
            ),
        );
        preds.insert(
            "b".into(),
            pred(
                &["gallbladder", "liver"],
                &[("liver", &["whole"])],
                Some("localization"),
            ),
        );
        let s = score(&golds, &preds, ScoreOptions::default());
        assert_eq!(s.missing_predictions, 1);
        assert!(
            (s.primary_top1_accuracy - 1.0 / 3.0).abs() < 1e-12,
            "either kidney is primary"
        );
        assert!((s.primary_top3_recall - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!((s.organ.tp, s.organ.fp, s.organ.fn_), (2, 2, 2));
        assert!((s.organ.micro_f1 - 0.5).abs() < 1e-12);
        // classes: kidney_right 0, kidney_left 1, ureter 0, liver 1, gallbladder 0, heart 0
        assert_eq!(s.organ.n_classes, 6);
        assert!((s.organ.macro_f1 - 2.0 / 6.0).abs() < 1e-12);
        assert!((s.overgeneration_rate - 0.5).abs() < 1e-12);
        assert!((s.task_accuracy - 1.0 / 3.0).abs() < 1e-12);
        let top1 = score(
            &golds,
            &preds,
            ScoreOptions {
                k: Some(1),
                strict: false,
            },
        );
        assert_eq!(top1.organ.fp, 1);
        assert_eq!(top1.location.tp, 1, "liver:whole is dropped with liver");
    }
}
