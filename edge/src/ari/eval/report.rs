//! The markdown of `docs/results/ari.md`: the paper's ARI table per split, its organ-wise
//! supplementary table, the organ-wise comparison of the methods and liver inclusion.

use std::fmt::Write as _;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use same_schemas::OrganKey;

use super::baselines::Method;
use super::{AriEvalRun, OrganRecord, Split};
pub use crate::ati::eval::report::DocumentMeta;
use crate::ati::eval::report::Rate;

/// Means over a set of case-organ pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    pub n: usize,
    /// Millimetres.
    pub centroid_mm: f64,
    pub axis_mm: [f64; 3],
    /// Percent.
    pub scale_pct: f64,
    pub iou: f64,
}

impl Summary {
    pub fn of<'a>(records: impl IntoIterator<Item = &'a OrganRecord>) -> Self {
        let mut s = Summary::default();
        for r in records {
            s.n += 1;
            s.centroid_mm += 1e3 * r.score.centroid_error_m;
            for a in 0..3 {
                s.axis_mm[a] += 1e3 * r.score.axis_error_m[a];
            }
            s.scale_pct += 100.0 * r.score.scale_error;
            s.iou += r.score.support_iou;
        }
        if s.n > 0 {
            let n = s.n as f64;
            s.centroid_mm /= n;
            s.axis_mm = s.axis_mm.map(|x| x / n);
            s.scale_pct /= n;
            s.iou /= n;
        }
        s
    }

    /// `| 22.55 | 9.02 | 9.23 | 15.09 | 16.10 | 0.391 |` cells (without the leading bar).
    fn cells(&self) -> String {
        if self.n == 0 {
            return "— | — | — | — | — | — |".into();
        }
        format!(
            "{:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} |",
            self.centroid_mm,
            self.axis_mm[0],
            self.axis_mm[1],
            self.axis_mm[2],
            self.scale_pct,
            self.iou
        )
    }
}

fn select(
    records: &[OrganRecord],
    split: Split,
    method: Method,
    organ: Option<OrganKey>,
) -> impl Iterator<Item = &OrganRecord> {
    records.iter().filter(move |r| {
        r.split == split && r.method == method && organ.is_none_or(|o| r.organ == o)
    })
}

/// Resamples of the paired bootstrap.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;
/// Seed of the paired bootstrap.
pub const BOOTSTRAP_SEED: u64 = 20_240_110;

/// The paired difference of centroid error `a − b` (mm) over the case-organ pairs both
/// methods scored in `split`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedDifference {
    pub n: usize,
    pub mean_mm: f64,
    /// Percentile bootstrap 95 % interval of the mean: [`BOOTSTRAP_RESAMPLES`] resamples of
    /// the pairs with replacement, seed [`BOOTSTRAP_SEED`]. The pairs of one subject are
    /// not independent, so the interval is, if anything, too narrow.
    pub ci_mm: (f64, f64),
}

impl PairedDifference {
    pub fn of(records: &[OrganRecord], split: Split, a: Method, b: Method) -> Option<Self> {
        let d: Vec<f64> = select(records, split, a, None)
            .filter_map(|ra| {
                select(records, split, b, Some(ra.organ))
                    .find(|rb| rb.subject == ra.subject)
                    .map(|rb| 1e3 * (ra.score.centroid_error_m - rb.score.centroid_error_m))
            })
            .collect();
        if d.is_empty() {
            return None;
        }
        let n = d.len();
        let mean = |v: &mut dyn Iterator<Item = f64>| v.sum::<f64>() / n as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
        let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
            .map(|_| mean(&mut (0..n).map(|_| d[rng.random_range(0..n)])))
            .collect();
        means.sort_by(f64::total_cmp);
        let at = |q: f64| means[((q * BOOTSTRAP_RESAMPLES as f64) as usize).min(means.len() - 1)];
        Some(PairedDifference {
            n,
            mean_mm: mean(&mut d.iter().copied()),
            ci_mm: (at(0.025), at(0.975)),
        })
    }
}

fn organs(records: &[OrganRecord], split: Split) -> Vec<OrganKey> {
    let mut o: Vec<OrganKey> = Vec::new();
    for r in records.iter().filter(|r| r.split == split) {
        if !o.contains(&r.organ) {
            o.push(r.organ);
        }
    }
    o
}

fn subjects(records: &[OrganRecord], split: Split) -> usize {
    let mut s: Vec<&str> = records
        .iter()
        .filter(|r| r.split == split)
        .map(|r| r.subject.as_str())
        .collect();
    s.sort_unstable();
    s.dedup();
    s.len()
}

/// The methods of `split` that `run` scored, in table order.
fn methods(run: &AriEvalRun, split: Split) -> Vec<Method> {
    let mut m = Method::COMPARED.to_vec();
    m.extend([Method::SamePooled, Method::Oracle]);
    m.retain(|m| {
        run.records
            .iter()
            .any(|r| r.split == split && r.method == *m)
    });
    m
}

fn split_title(split: Split) -> &'static str {
    match split {
        Split::LeaveOneOut => "real subjects, leave-one-subject-out",
        Split::VirtualHeldOut => "held-out virtual subjects (**synthetic**)",
    }
}

/// The liver inclusion rate of `method` in `split`.
pub fn inclusion(records: &[OrganRecord], split: Split, method: Method) -> Rate {
    let mut rate = Rate::default();
    for r in select(records, split, method, None).filter(|r| r.targets > 0) {
        rate.hits += r.included;
        rate.n += r.targets;
    }
    rate
}

const HEADER: &str =
    "| centroid err. (mm) | x (mm) | y (mm) | z (mm) | scale err. (%) | support IoU |";
const RULE: &str = "|---|---|---|---|---|---|";

/// The results tables in markdown.
pub fn tables(run: &AriEvalRun) -> String {
    let mut md = String::new();
    let splits = [Split::LeaveOneOut, Split::VirtualHeldOut];
    for (i, split) in splits.iter().enumerate() {
        let _ = writeln!(
            md,
            "### Table {}. ARI, {} — {} subjects, mean over case-organ pairs\n",
            i + 1,
            split_title(*split),
            subjects(&run.records, *split)
        );
        let _ = writeln!(md, "| method | N pairs {HEADER}\n|---|---{RULE}");
        for m in methods(run, *split) {
            let s = Summary::of(select(&run.records, *split, m, None));
            let _ = writeln!(md, "| {} | {} | {}", m.label(), s.n, s.cells());
        }
        md.push('\n');
    }
    for (i, split) in splits.iter().enumerate() {
        let _ = writeln!(
            md,
            "### Table S{}. Organ-wise SAMe, {} (N = subjects)\n",
            i + 1,
            split_title(*split)
        );
        let _ = writeln!(md, "| organ | N {HEADER}\n|---|---{RULE}");
        for organ in organs(&run.records, *split) {
            let s = Summary::of(select(&run.records, *split, Method::Same, Some(organ)));
            let _ = writeln!(md, "| {} | {} | {}", organ.as_str(), s.n, s.cells());
        }
        md.push('\n');
    }
    for (i, split) in splits.iter().enumerate() {
        let list = methods(run, *split);
        let _ = writeln!(
            md,
            "### Table {}. Centroid error (mm) by organ and method, {}\n",
            i + 3,
            split_title(*split)
        );
        let _ = writeln!(
            md,
            "| organ | N | {} |\n|---|---|{}",
            list.iter()
                .map(|m| m.label())
                .collect::<Vec<_>>()
                .join(" | "),
            "---|".repeat(list.len())
        );
        for organ in organs(&run.records, *split) {
            let n = Summary::of(select(&run.records, *split, Method::Same, Some(organ))).n;
            let cells: Vec<String> = list
                .iter()
                .map(|m| {
                    let s = Summary::of(select(&run.records, *split, *m, Some(organ)));
                    if s.n == 0 {
                        "—".into()
                    } else {
                        format!("{:.1}", s.centroid_mm)
                    }
                })
                .collect();
            let _ = writeln!(md, "| {} | {n} | {} |", organ.as_str(), cells.join(" | "));
        }
        md.push('\n');
    }
    let title = format!(
        "Table 5. Liver target-in-organ inclusion at {:.0} mm (%, Wilson 95 % CI; targets: the centroid and 3 landmarks per subject)",
        1e3 * run.protocol.inclusion_tolerance_m
    );
    let all = methods(run, Split::VirtualHeldOut);
    by_split(&mut md, &title, &all, |m, split| {
        inclusion(&run.records, split, m).cell()
    });
    let others: Vec<Method> = all.into_iter().filter(|m| *m != Method::Same).collect();
    by_split(
        &mut md,
        "Table 6. Centroid error of SAMe minus each method (mm; mean over the case-organ pairs both scored, paired bootstrap 95 % interval; negative: SAMe closer)",
        &others,
        |m, split| match PairedDifference::of(&run.records, split, Method::Same, m) {
            Some(d) => format!(
                "{:+.2} [{:+.2}, {:+.2}] (n={})",
                d.mean_mm, d.ci_mm.0, d.ci_mm.1, d.n
            ),
            None => "—".into(),
        },
    );
    md
}

/// A table with one row per method of `rows` and one column per split, titled `title`.
fn by_split(md: &mut String, title: &str, rows: &[Method], cell: impl Fn(Method, Split) -> String) {
    let splits = [Split::LeaveOneOut, Split::VirtualHeldOut];
    let _ = writeln!(
        md,
        "### {title}\n\n| method | {} | {} |\n|---|---|---|",
        split_title(splits[0]),
        split_title(splits[1])
    );
    for m in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            m.label(),
            cell(*m, splits[0]),
            cell(*m, splits[1])
        );
    }
    md.push('\n');
}

/// The whole `docs/results/ari.md`.
pub fn document(run: &AriEvalRun, meta: &DocumentMeta) -> String {
    let mut md = String::new();
    meta.write_header(&mut md, "ARI evaluation");
    let _ = writeln!(
        md,
        "* Committed prior `ari_prior_v3.json` sha256 `{}` (not scored: it has seen every subject; each fold trains its own prior with the committed recipe, `edge/src/ari/recipe.rs`).",
        meta.committed_prior_sha256
    );
    for p in &run.priors {
        let _ = writeln!(
            md,
            "* Prior for {}: sha256 `{}`, reference `{}`, {} training subjects, trained in {:.1} s.",
            p.label,
            p.sha256,
            p.reference,
            p.training_subjects,
            p.train_time.as_secs_f64()
        );
    }
    let pr = &run.protocol;
    let _ = writeln!(
        md,
        "* Protocol (fixed before any result; `edge/src/ari/eval/mod.rs`): virtual population {} per real subject, seed {}; `v0..v{}` of each train the virtual-split prior, the other {} of each are held out (synthetic); ridge λ = {} for the prior and the regression baselines; regressions pooled by `recipe::pooling` (within-subject up to 10 real subjects: introduced after the first, pooled results, whose fit stays in the tables as the ablation row); skeletons from the body fit to each skin, no further noise; inclusion tolerance {:.0} mm.",
        pr.virtual_per_subject,
        pr.seed,
        pr.virtual_training.saturating_sub(1),
        pr.virtual_per_subject.saturating_sub(pr.virtual_training),
        pr.lambda,
        1e3 * pr.inclusion_tolerance_m
    );
    meta.write_timings(&mut md, &run.timings, &run.skipped);
    let _ = writeln!(md, "\n## Results\n");
    md.push_str(&tables(run));
    md.push_str(NOTES);
    md
}

/// How to read the tables (no numbers: those come from the run).
const NOTES: &str = "
## Methods and metrics

All methods place the organ in the test subject's ACS (hips and shoulders, x left,
y superior, z anterior) and are fitted on the samples the fold's prior keeps; they differ
in what the organ's centroid displacement and log-scales are conditioned on
(`edge/src/ari/eval/baselines.rs`):

* **SAMe**: the prior's ridge regressors on `φ` of the organ's own 3 joints, with the
  recipe's pooling (`edge/src/ari/recipe.rs`, `pooling`): with at most 10 real subjects
  behind the training set the slope is learned within each real subject (across its
  synthetic copies) and every real subject weighs alike in the intercept.
* **SAMe, pooled regression (paper's)**: the same prior refitted with every sample pooled,
  as the paper fits it: an ablation of the pooling. The regression baselines below use the
  recipe's pooling, like SAMe.
* **Template mean**: the training mean (no personalization).
* **PCA subspace**: the mean surface of a point-distribution model of the organ (template
  vertices' ICP correspondences on the training organs, in the ACS); with no subject
  observation its mode coefficients are zero.
* **Global body-shape-only**: ridge on the skin's bounding-box extents (3 numbers).
* **Skin-only conditioning**: ridge on the skin's breadth and depth at 7 heights of the trunk
  (14 numbers).
* **Generator oracle** (virtual split only): the real organ carried by the virtual subject's
  body warp, without the organ's own shift and scale draw: the conditional mean of the
  generator given the skeleton, the floor of any skeleton-conditioned prior there.

Centroid error: Euclidean, to the vertex centroid of the true surface; per-axis: absolute,
in the subject's ACS axes. Scale error: mean over the ACS axes of the relative error of the
bounding-box extent. Support IoU: IoU of the two ACS-aligned bounding boxes. Inclusion: a
target counts when it is inside the true liver (label volume) or within the tolerance of
its surface (nearest surface vertex).

## Reading the tables

* Layout follows the paper's ARI table and its organ-wise supplementary table, but the
  scored subjects are the two ICRP phantoms (and virtual subjects warped from them), not 35
  Quadra-HC cases: the real rows have N = 2 per organ. Each leave-one-out prior is trained
  on the other phantom, the HuBMAP Visible Human male (training only: it has meshes but no
  labelled volume), the TotalSegmentator example (training only: an abdominal CT whose
  skeleton above T11 is extrapolated by the body fit to its field of view) and their
  virtual subjects: three real subjects per fold (two for the organs the CT cuts off), so
  the regressors mostly learn the virtual population's body-scale relations. Real figures
  are anecdotal.
* Pooling: two or three real anatomies cannot identify a slope on 10 features. Pooled, a
  fold's regressors read the differences between the other phantom's, the HuBMAP male's
  and the CT's anatomies as an effect of their skeletons and carry it to the held-out skeleton; the
  pooled row shows it (the pancreas). Within-subject pooling learns only how each anatomy
  moves with its own body, and averages the anatomies. On the virtual split the order
  reverses: there a held-out subject is a copy of a training anatomy, and a pooled
  regressor that recognises which one from its skeleton is rewarded for it.
* Every subject's skeleton is the rig of the body model fitted to its skin
  (`edge/src/ari/cohort/rig.rs`), as at run time; the ACS and the features come from it.
* The lungs are the two organ keys `lung_left` and `lung_right` (the paper's one \"lung\").
  The aorta and inferior vena cava are labelled only by the TotalSegmentator example, which
  trains every prior but is not scored (one real subject), so those rows are absent.
* Virtual rows are **synthetic**: the held-out virtual subjects share their real subject
  with the training set, so they measure how well each method recovers the generator's
  body-scale relation, bounded below by the oracle row.
";

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::ari::eval::metrics::OrganScore;

    fn record(subject: &str, organ: &str, method: Method, error_mm: f64) -> OrganRecord {
        OrganRecord {
            split: Split::LeaveOneOut,
            subject: subject.into(),
            synthetic: false,
            organ: OrganKey::new(organ).expect("organ"),
            method,
            score: OrganScore {
                centroid_error_m: error_mm * 1e-3,
                axis_error_m: Vector3::zeros(),
                scale_error: 0.0,
                support_iou: 0.0,
            },
            included: 0,
            targets: 0,
        }
    }

    #[test]
    fn paired_differences_pair_by_subject_and_organ() {
        let mut records = Vec::new();
        for (i, s) in ["a", "b", "c"].iter().enumerate() {
            for organ in ["liver", "spleen"] {
                let e = 10.0 + i as f64;
                records.push(record(s, organ, Method::Same, e));
                records.push(record(s, organ, Method::TemplateMean, e + 4.0));
            }
        }
        // A pair only one method scored does not count.
        records.push(record("d", "liver", Method::Same, 99.0));
        let d = PairedDifference::of(
            &records,
            Split::LeaveOneOut,
            Method::Same,
            Method::TemplateMean,
        )
        .expect("pairs");
        assert_eq!(d.n, 6);
        // A constant difference: the mean and both ends of the interval are it.
        assert!((d.mean_mm + 4.0).abs() < 1e-9);
        assert!((d.ci_mm.0 + 4.0).abs() < 1e-9 && (d.ci_mm.1 + 4.0).abs() < 1e-9);
        assert!(
            PairedDifference::of(
                &records,
                Split::VirtualHeldOut,
                Method::Same,
                Method::TemplateMean
            )
            .is_none()
        );
    }
}
