//! Rates, intervals and the markdown tables of `docs/results/ati.md`.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use same_schemas::OrganKey;

use super::cohort::EvalRun;
use super::{Arm, Protocol, TrialRecord};

/// What the results document states besides the tables.
#[derive(Debug, Clone, PartialEq)]
pub struct DocumentMeta {
    /// The exact command line.
    pub command: String,
    /// `(file, sha256)` of every input data file.
    pub data: Vec<(String, String)>,
    /// The committed prior's sha256 (for reference; each split trains its own).
    pub committed_prior_sha256: String,
    pub import_s: f64,
    pub total_s: f64,
}

impl DocumentMeta {
    /// The report's title, its provenance line (the command) and the input files' hashes
    /// with the phantoms' citation.
    pub fn write_header(&self, md: &mut String, title: &str) {
        let _ = writeln!(
            md,
            "# {title}\n\nProduced by `{}` (every number below comes from that command). \
             Rows and columns marked *virtual* are **synthetic** subjects.\n",
            self.command
        );
        let _ = writeln!(md, "## Inputs and assets\n");
        for (file, sha) in &self.data {
            let _ = writeln!(md, "* Data `{file}`: sha256 `{sha}`.");
        }
        let _ = writeln!(
            md,
            "* ICRP, 2009. Adult Reference Computational Phantoms. ICRP Publication 110. Ann. ICRP 39 (2)."
        );
    }

    /// The report's timings line (the import, each `timings` step, the total) and what was
    /// skipped, as Markdown list items.
    pub fn write_timings(
        &self,
        md: &mut String,
        timings: &[(String, std::time::Duration)],
        skipped: &[String],
    ) {
        let _ = write!(md, "* Timings: import {:.1} s", self.import_s);
        for (label, d) in timings {
            let _ = write!(md, "; {label} {:.1} s", d.as_secs_f64());
        }
        let _ = writeln!(
            md,
            "; total {:.1} s (dev profile, shared 2-core machine).",
            self.total_s
        );
        if !skipped.is_empty() {
            let _ = writeln!(md, "* Skipped: {}.", skipped.join("; "));
        }
    }
}

/// The whole `docs/results/ati.md`: command, inputs and asset hashes, protocol, timings and
/// the [`tables`].
pub fn document(run: &EvalRun, protocol: &Protocol, meta: &DocumentMeta) -> String {
    let mut md = String::new();
    meta.write_header(&mut md, "ATI evaluation (simulated)");
    let _ = writeln!(
        md,
        "* Committed prior `ari_prior_v3.json` sha256 `{}` (not used for the tables: every split trains its own prior, below, with the committed training recipe).",
        meta.committed_prior_sha256
    );
    for (label, sha, n, time) in &run.priors {
        let _ = writeln!(
            md,
            "* Prior for {label}: sha256 `{sha}`, {n} training subjects, trained in {:.1} s.",
            time.as_secs_f64()
        );
    }
    let _ = writeln!(
        md,
        "* Virtual population: {} per real subject, seed {}; `v0..v{}` of each train the virtual-split prior, the other {} of each are held out (synthetic).",
        protocol.virtual_per_subject,
        crate::ari::recipe::POPULATION_SEED,
        protocol.virtual_training.saturating_sub(1),
        protocol
            .virtual_per_subject
            .saturating_sub(protocol.virtual_training)
    );
    let f = &protocol.fan;
    let _ = writeln!(
        md,
        "* Protocol (fixed before any result; `edge/src/ati/eval/mod.rs`): fan {:.0}°, {:.0}-{:.0} cm, {} rays, {:.0} mm steps, shadowing from {:.0} mm, plane half-thickness {:.0} mm; hit share {:.1} % (also {:.1} % and {:.1} %); body-fit noise {:.0} mm per joint and axis; breathing amplitude N({:.1}, {:.1}) mm times a uniform phase; {} trials per real subject, {} per virtual subject; ATI K = 3, the rank-1 candidate is scanned.",
        f.fov_rad.to_degrees(),
        100.0 * f.min_depth_m,
        100.0 * f.max_depth_m,
        f.rays,
        1e3 * f.step_m,
        1e3 * f.shadow_from_m,
        1e3 * f.half_thickness_m,
        100.0 * protocol.hit_share,
        50.0 * protocol.hit_share,
        200.0 * protocol.hit_share,
        1e3 * protocol.fit_noise_m,
        1e3 * protocol.breathing_m.0,
        1e3 * protocol.breathing_m.1,
        protocol.trials_real,
        protocol.trials_virtual
    );
    meta.write_timings(&mut md, &run.timings, &run.skipped);
    let _ = writeln!(md, "\n## Results\n");
    md.push_str(&tables(&run.records, protocol));
    md.push_str(NOTES);
    md
}

/// How to read the tables (no numbers: those come from the run).
const NOTES: &str = "
## Reading the tables

* Layout follows the paper's ATI tables (organ-hit rate per target, SAMe Hit, keypoint
  baseline, the ARI-only ablation), but the subjects, probe and hit rule are this
  simulation's, so the figures are not comparable to the paper's patient experiments.
* Real rows are two phantoms (ICRP AM and AF), each with a prior trained without it; the
  trial count is per subject, and trials of one subject are correlated, so the Wilson
  intervals (trial level) are optimistic.
* Virtual rows are **synthetic**: held-out virtual subjects warped from the same two
  phantoms that (with their other virtual subjects) trained the virtual-split prior; their
  BMI follows from the body scales and rarely leaves 20-25 kg/m².
* Bowel gas is not modelled (ICRP labels bowel contents, not gas), so anterior paths through
  the bowel are unrealistically clear: this favours the ARI-only anterior projection,
  especially for the retroperitoneal kidney.
* The kidney fills only a few percent of a 25 cm fan, which is why its rates collapse at the
  doubled share; the share was fixed before the run and is not tuned.
";

/// A proportion with its Wilson 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rate {
    pub hits: usize,
    pub n: usize,
}

impl Rate {
    pub fn add(&mut self, hit: bool) {
        self.hits += usize::from(hit);
        self.n += 1;
    }

    pub fn value(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.hits as f64 / self.n as f64
        }
    }

    /// The Wilson score interval at z = 1.96.
    pub fn wilson(&self) -> (f64, f64) {
        if self.n == 0 {
            return (0.0, 1.0);
        }
        let (n, p, z) = (self.n as f64, self.value(), 1.96f64);
        let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
        let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
        ((centre - half).max(0.0), (centre + half).min(1.0))
    }

    /// `72.5 [64.1, 79.6] (n=120)`, in percent; `—` without samples.
    pub fn cell(&self) -> String {
        if self.n == 0 {
            return "—".into();
        }
        let (lo, hi) = self.wilson();
        format!(
            "{:.1} [{:.1}, {:.1}] (n={})",
            100.0 * self.value(),
            100.0 * lo,
            100.0 * hi,
            self.n
        )
    }
}

/// Which records a column takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cohort {
    Real,
    /// Virtual subjects (synthetic).
    Virtual,
}

impl Cohort {
    fn takes(self, r: &TrialRecord) -> bool {
        r.synthetic == (self == Cohort::Virtual)
    }
}

/// The BMI strata of the paper's analysis, kg/m².
pub const BMI_STRATA: [(&str, f64, f64); 4] = [
    ("< 20", f64::NEG_INFINITY, 20.0),
    ("20-25", 20.0, 25.0),
    ("25-30", 25.0, 30.0),
    ("≥ 30", 30.0, f64::INFINITY),
];

/// The organ-hit rate of `arm` (or "SAMe Hit" for `None`: any SAMe target of the trial).
pub fn hit_rate(
    records: &[TrialRecord],
    organ: OrganKey,
    arm: Option<&Arm>,
    share: f64,
    keep: impl Fn(&TrialRecord) -> bool,
) -> Rate {
    let mut rate = Rate::default();
    match arm {
        Some(arm) => {
            for r in records
                .iter()
                .filter(|r| r.organ == organ && &r.arm == arm && keep(r))
            {
                rate.add(r.share >= share);
            }
        }
        None => {
            let mut trials: BTreeMap<(&str, u32), bool> = BTreeMap::new();
            for r in records
                .iter()
                .filter(|r| r.organ == organ && matches!(r.arm, Arm::Same(_)) && keep(r))
            {
                *trials.entry((r.subject.as_str(), r.trial)).or_default() |= r.share >= share;
            }
            for hit in trials.values() {
                rate.add(*hit);
            }
        }
    }
    rate
}

/// The anatomy-match rate of `arm`.
pub fn match_rate(records: &[TrialRecord], organ: OrganKey, arm: &Arm, cohort: Cohort) -> Rate {
    let mut rate = Rate::default();
    for r in records
        .iter()
        .filter(|r| r.organ == organ && &r.arm == arm && cohort.takes(r))
    {
        rate.add(r.anatomy_match);
    }
    rate
}

fn arms(records: &[TrialRecord], organ: OrganKey) -> Vec<Arm> {
    let mut same: Vec<Arm> = records
        .iter()
        .filter(|r| r.organ == organ && matches!(r.arm, Arm::Same(_)))
        .map(|r| r.arm.clone())
        .collect();
    same.sort_by_key(|a| match a {
        Arm::Same(l) => (!l.is_whole(), l.as_str().to_owned()),
        _ => (true, String::new()),
    });
    same.dedup();
    same
}

fn organs(records: &[TrialRecord]) -> Vec<OrganKey> {
    let mut o: Vec<OrganKey> = Vec::new();
    for r in records {
        if !o.contains(&r.organ) {
            o.push(r.organ);
        }
    }
    o
}

/// The results tables in markdown: organ hit (trial level), SAMe Hit, baseline and ablation;
/// the share sensitivity; anatomy match; the BMI strata of the virtual subjects.
pub fn tables(records: &[TrialRecord], protocol: &Protocol) -> String {
    let s = protocol.hit_share;
    let mut md = String::new();
    let real = |r: &TrialRecord| !r.synthetic;
    let virt = |r: &TrialRecord| r.synthetic;
    let _ = writeln!(
        md,
        "### Table 1. Organ hit rate (%, trial level, Wilson 95 % CI), share ≥ {:.1} % of the fan\n",
        100.0 * s
    );
    let _ = writeln!(
        md,
        "| organ | method / target | real ICRP, leave-one-out | virtual held-out (synthetic) |\n|---|---|---|---|"
    );
    for organ in organs(records) {
        let mut rows: Vec<(String, Option<Arm>)> = arms(records, organ)
            .into_iter()
            .map(|a| (a.label(), Some(a)))
            .collect();
        rows.push(("**SAMe Hit** (any of the 4 targets)".into(), None));
        rows.push((Arm::KeypointBaseline.label(), Some(Arm::KeypointBaseline)));
        rows.push((Arm::AriOnly.label(), Some(Arm::AriOnly)));
        for (label, arm) in rows {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                organ.as_str(),
                label,
                hit_rate(records, organ, arm.as_ref(), s, real).cell(),
                hit_rate(records, organ, arm.as_ref(), s, virt).cell()
            );
        }
    }
    let _ = writeln!(
        md,
        "\n### Table 2. Sensitivity to the hit share (%, trial level)\n\n| organ | method | cohort | share {:.1} % | share {:.1} % (fixed) | share {:.1} % |\n|---|---|---|---|---|---|",
        50.0 * s,
        100.0 * s,
        200.0 * s
    );
    for organ in organs(records) {
        for (label, arm) in [
            ("SAMe Hit", None),
            ("keypoint baseline", Some(Arm::KeypointBaseline)),
            ("ARI-only", Some(Arm::AriOnly)),
        ] {
            for (name, keep) in [
                ("real", &real as &dyn Fn(&TrialRecord) -> bool),
                ("virtual (synthetic)", &virt),
            ] {
                let cell = |share: f64| {
                    let r = hit_rate(records, organ, arm.as_ref(), share, keep);
                    if r.n == 0 {
                        "—".to_owned()
                    } else {
                        format!("{:.1}", 100.0 * r.value())
                    }
                };
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} |",
                    organ.as_str(),
                    label,
                    name,
                    cell(0.5 * s),
                    cell(s),
                    cell(2.0 * s)
                );
            }
        }
    }
    let _ = writeln!(
        md,
        "\n### Table 3. Anatomy match (%, the designated landmark in the imaging plane's field)\n\n| organ | method / target | real ICRP, leave-one-out | virtual held-out (synthetic) |\n|---|---|---|---|"
    );
    for organ in organs(records) {
        let mut list = arms(records, organ);
        list.push(Arm::KeypointBaseline);
        list.push(Arm::AriOnly);
        for arm in list {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                organ.as_str(),
                arm.label(),
                match_rate(records, organ, &arm, Cohort::Real).cell(),
                match_rate(records, organ, &arm, Cohort::Virtual).cell()
            );
        }
    }
    let _ = writeln!(
        md,
        "\n### Table 4. Organ hit by BMI stratum, virtual held-out subjects (synthetic; %, share ≥ {:.1} %)\n\n| organ | method | BMI < 20 | 20-25 | 25-30 | ≥ 30 |\n|---|---|---|---|---|---|",
        100.0 * s
    );
    for organ in organs(records) {
        for (label, arm) in [
            ("SAMe Hit", None),
            ("keypoint baseline", Some(Arm::KeypointBaseline)),
            ("ARI-only", Some(Arm::AriOnly)),
        ] {
            let cells: Vec<String> = BMI_STRATA
                .iter()
                .map(|(_, lo, hi)| {
                    hit_rate(records, organ, arm.as_ref(), s, |r| {
                        r.synthetic && r.bmi.is_some_and(|b| b >= *lo && b < *hi)
                    })
                    .cell()
                })
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} |",
                organ.as_str(),
                label,
                cells.join(" | ")
            );
        }
    }
    let no_access = records.iter().filter(|r| r.no_access).count();
    let shadowed: Vec<f64> = records
        .iter()
        .filter(|r| !r.no_access)
        .map(|r| r.shadowed)
        .collect();
    let mean_shadow = shadowed.iter().sum::<f64>() / shadowed.len().max(1) as f64;
    let _ = writeln!(
        md,
        "\nPoses: {} ({} without access); mean shadowed target share {:.1} % of the fan.",
        records.len(),
        no_access,
        100.0 * mean_shadow
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use same_schemas::LocationKey;

    #[test]
    fn wilson_interval_of_known_cases() {
        let r = Rate { hits: 5, n: 10 };
        let (lo, hi) = r.wilson();
        assert!(
            (lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(Rate::default().cell(), "—");
    }

    #[test]
    fn same_hit_is_any_target_of_the_trial() {
        let liver = OrganKey::new("liver").unwrap();
        let rec = |trial: u32, arm: Arm, share: f64| TrialRecord {
            subject: "s".into(),
            synthetic: false,
            bmi: None,
            trial,
            organ: liver,
            arm,
            share,
            shadowed: 0.0,
            anatomy_match: false,
            no_access: false,
        };
        let dome = LocationKey::new("hepatic_dome").unwrap();
        let records = vec![
            rec(0, Arm::Same(LocationKey::WHOLE), 0.01),
            rec(0, Arm::Same(dome.clone()), 0.2),
            rec(1, Arm::Same(LocationKey::WHOLE), 0.01),
            rec(1, Arm::Same(dome), 0.02),
        ];
        let any = hit_rate(&records, liver, None, 0.05, |_| true);
        assert_eq!((any.hits, any.n), (1, 2));
        let centroid = hit_rate(
            &records,
            liver,
            Some(&Arm::Same(LocationKey::WHOLE)),
            0.05,
            |_| true,
        );
        assert_eq!((centroid.hits, centroid.n), (0, 2));
    }
}
