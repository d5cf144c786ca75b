//! The CI smoke version of `same eval ati`: the whole protocol (import, virtual population,
//! leave-one-out and virtual-split priors with the skeleton prior and the keypoint baseline,
//! seeded trials, fan scans, tables) on two small **synthetic** voxel phantoms, in seconds.
//! The full evaluation on the ICRP phantoms is `same eval ati` (see `docs/results/ati.md`).

mod eval_support;

use nalgebra::{Matrix3, Vector3};
use same_edge::ari::import::volume::{Affine, LabelVolume};
use same_edge::ati::eval::cohort::{RealSubject, run};
use same_edge::ati::eval::{Arm, Protocol, report};
use same_schemas::{LocationKey, OrganKey};

const TABLE: &str = "id\tname\tgroup
1\tSkin\tskin
2\tResidual tissue\tresidual_soft_tissue
3\tLiver\tliver
4\tKidney, right\tright_kidney
5\tKidney, left\tleft_kidney
6\tRibs\tribs
7\tThoracic spine\tspine_thoracic
8\tLumbar spine\tspine_lumbar
9\tPelvis\tpelvis
10\tSternum\tsternum
11\tLung, right\tlung_right
12\tLung, left\tlung_left
13\tSacrum\tsacrum
";

const VOXEL_M: f64 = 0.005;

/// Quality floor (a regression guard, not a target): SAMe's liver hit rate (any SAMe target
/// of a trial reaching the organ) on the smoke protocol must stay above this. Measured
/// 1.000 (6 of 6 trials, 2026-12-22); the bound lets two of the six trials miss
/// (docs/ci-budget.md, "Quality floors").
const SMOKE_LIVER_HIT_RATE: f64 = 0.6;

/// A synthetic trunk (body axes, metres) scaled by `s`: an elliptic-cylinder body, a liver,
/// kidneys, lungs, a banded rib cage, a spine, a sternum, a pelvic ring and a sacrum.
fn phantom_labels(s: f64) -> LabelVolume {
    let lo = Vector3::new(-0.2, -0.16, -0.15) * s;
    let dims = [
        (0.4 * s / VOXEL_M) as usize,
        (0.9 * s / VOXEL_M) as usize,
        (0.3 * s / VOXEL_M) as usize,
    ];
    let ell = |p: &Vector3<f64>, c: [f64; 3], r: [f64; 3]| {
        (0..3)
            .map(|a| ((p[a] - c[a] * s) / (r[a] * s)).powi(2))
            .sum::<f64>()
            <= 1.0
    };
    let mut labels = vec![0u16; dims[0] * dims[1] * dims[2]];
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = lo + Vector3::new(i as f64, j as f64, k as f64) * VOXEL_M;
                let q = p / s;
                let radial = (q.x / 0.16).powi(2) + (q.z / 0.12).powi(2);
                if radial > 1.0 || !(-0.12..0.7).contains(&q.y) {
                    continue;
                }
                let theta = q.x.atan2(q.z).abs();
                let rib_band = ((q.y - 0.40) / 0.03).fract() < 0.5;
                let label = if ell(&p, [0.0, 0.5, -0.09], [0.016, 0.25, 0.016]) {
                    if q.y > 0.3 { 7 } else { 8 }
                } else if (0.40..0.62).contains(&q.y)
                    && (0.7..0.95).contains(&radial)
                    && theta > 0.5
                    && rib_band
                {
                    6
                } else if q.x.abs() < 0.015 && (0.50..0.64).contains(&q.y) && q.z > 0.10 {
                    10
                } else if (0.0..0.12).contains(&q.y) && (0.65..0.9).contains(&radial) && theta > 0.6
                {
                    9
                } else if ell(&p, [0.0, 0.02, -0.08], [0.04, 0.04, 0.02]) {
                    13
                } else if ell(&p, [-0.07, 0.56, 0.0], [0.06, 0.08, 0.07]) {
                    11
                } else if ell(&p, [0.07, 0.56, 0.0], [0.06, 0.08, 0.07]) {
                    12
                } else if ell(&p, [-0.07, 0.40, 0.03], [0.08, 0.06, 0.06]) {
                    3
                } else if ell(&p, [-0.065, 0.30, -0.06], [0.03, 0.05, 0.025]) {
                    4
                } else if ell(&p, [0.065, 0.32, -0.06], [0.03, 0.05, 0.025]) {
                    5
                } else {
                    2
                };
                labels[i + dims[0] * (j + dims[1] * k)] = label;
            }
        }
    }
    let affine = Affine {
        linear: Matrix3::identity() * VOXEL_M,
        offset: lo,
    };
    LabelVolume::new(dims, labels, affine).expect("volume")
}

fn subject(id: &str, s: f64) -> RealSubject {
    eval_support::toy_subject(id, phantom_labels(s), TABLE, VOXEL_M, s)
}

#[test]
fn smoke_eval_on_synthetic_phantoms() {
    let reals = vec![subject("synthetic_a", 1.0), subject("synthetic_b", 1.08)];
    for r in &reals {
        for bone in ["rib_cage", "spine", "pelvis", "sternum", "sacrum"] {
            assert!(r.subject.bones.contains_key(bone), "{bone} meshed");
        }
    }
    let protocol = Protocol {
        trials_real: 2,
        trials_virtual: 1,
        virtual_per_subject: 3,
        virtual_training: 2,
        ..Protocol::default()
    };
    let out = run(&reals, &[], &protocol, |_| {}).unwrap();
    assert!(out.skipped.is_empty(), "{:?}", out.skipped);
    assert_eq!(
        out.priors.len(),
        3,
        "two leave-one-out priors and the virtual split"
    );
    let liver = OrganKey::new("liver").unwrap();
    let kidney = OrganKey::new("kidney_right").unwrap();
    // Per trial and organ: 4 SAMe targets, the keypoint baseline and the ARI-only ablation.
    let trials = 2 * 2 + 2;
    assert_eq!(out.records.len(), trials * 2 * 6);
    for r in &out.records {
        assert!(
            (0.0..=1.0).contains(&r.share) && (0.0..=1.0).contains(&r.shadowed),
            "{r:?}"
        );
    }
    assert!(
        out.records
            .iter()
            .any(|r| r.arm == Arm::Same(LocationKey::new("renal_hilum").unwrap()))
    );
    // The synthetic liver is large and anterior: SAMe reaches it in some trial.
    let any = report::hit_rate(&out.records, liver, None, protocol.hit_share, |_| true);
    assert!(any.hits > 0, "{any:?}");
    println!(
        "SAMe liver hit rate {:.3} ({} of {} trials; floor {SMOKE_LIVER_HIT_RATE})",
        any.value(),
        any.hits,
        any.n
    );
    assert!(
        any.value() > SMOKE_LIVER_HIT_RATE,
        "SAMe's liver hit rate {any:?} is under the floor {SMOKE_LIVER_HIT_RATE}"
    );
    let md = report::tables(&out.records, &protocol);
    for needle in [
        "SAMe Hit",
        "keypoint baseline",
        "ARI-only",
        "BMI",
        kidney.as_str(),
    ] {
        assert!(md.contains(needle), "{needle} in\n{md}");
    }
    // Seeded: the same protocol gives the same records.
    let again = run(&reals, &[], &protocol, |_| {}).unwrap();
    assert_eq!(out.records, again.records);
}
