//! The CI smoke version of `same eval ari`: the whole protocol (import, virtual population,
//! leave-one-out and virtual-split priors with the committed recipe, the four baselines,
//! the generator oracle, the metrics and the report) on two small **synthetic** voxel
//! phantoms, in seconds. The full evaluation on the ICRP phantoms is `same eval ari`
//! (`docs/results/ari.md`).

mod eval_support;

use nalgebra::{Matrix3, Vector3};
use same_edge::ari::cohort::virtual_population::generate_warped;
use same_edge::ari::eval::baselines::Method;
use same_edge::ari::eval::{Protocol, Split, report, run};
use same_edge::ari::import::volume::{Affine, LabelVolume};
use same_edge::ati::eval::cohort::RealSubject;

const TABLE: &str = "id\tname\tgroup
1\tSkin\tskin
2\tResidual tissue\tresidual_soft_tissue
3\tLiver\tliver
4\tKidney, right\tright_kidney
5\tKidney, left\tleft_kidney
6\tSpleen\tspleen
7\tUrinary bladder\turinary_bladder
";

const VOXEL_M: f64 = 0.005;

/// Quality floor (a regression guard, not a target): SAMe's mean centroid error over every
/// scored case-organ pair of the smoke protocol must stay under this, metres. Measured
/// 25.6 mm over 30 pairs (2026-12-22); the bound leaves a 35 % margin (docs/ci-budget.md,
/// "Quality floors").
const SMOKE_MEAN_CENTROID_ERROR_M: f64 = 0.035;

/// A synthetic trunk (body axes, metres) scaled by `s`, with the liver lowered by `drop_m`:
/// an elliptic-cylinder body, a liver, kidneys, a spleen and a bladder.
fn phantom_labels(s: f64, drop_m: f64) -> LabelVolume {
    let lo = Vector3::new(-0.2, -0.16, -0.15) * s;
    let dims = [
        (0.4 * s / VOXEL_M) as usize,
        (0.9 * s / VOXEL_M) as usize,
        (0.3 * s / VOXEL_M) as usize,
    ];
    let organs: [(u16, [f64; 3], [f64; 3]); 5] = [
        (3, [-0.07, 0.40 - drop_m / s, 0.03], [0.08, 0.06, 0.06]),
        (4, [-0.065, 0.30, -0.06], [0.03, 0.05, 0.025]),
        (5, [0.065, 0.32, -0.06], [0.03, 0.05, 0.025]),
        (6, [0.08, 0.42, -0.03], [0.035, 0.05, 0.03]),
        (7, [0.0, 0.03, 0.05], [0.04, 0.035, 0.035]),
    ];
    let mut labels = vec![0u16; dims[0] * dims[1] * dims[2]];
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let q = (lo + Vector3::new(i as f64, j as f64, k as f64) * VOXEL_M) / s;
                if (q.x / 0.16).powi(2) + (q.z / 0.12).powi(2) > 1.0 || !(-0.12..0.7).contains(&q.y)
                {
                    continue;
                }
                let inside = |c: [f64; 3], r: [f64; 3]| {
                    (0..3).map(|a| ((q[a] - c[a]) / r[a]).powi(2)).sum::<f64>() <= 1.0
                };
                labels[i + dims[0] * (j + dims[1] * k)] = organs
                    .iter()
                    .find(|(_, c, r)| inside(*c, *r))
                    .map_or(2, |(l, _, _)| *l);
            }
        }
    }
    let affine = Affine {
        linear: Matrix3::identity() * VOXEL_M,
        offset: lo,
    };
    LabelVolume::new(dims, labels, affine).expect("volume")
}

fn subject(id: &str, s: f64, drop_m: f64) -> RealSubject {
    eval_support::toy_subject(id, phantom_labels(s, drop_m), TABLE, VOXEL_M, s)
}

#[test]
fn smoke_eval_on_synthetic_phantoms() {
    let reals = vec![
        subject("synthetic_a", 1.0, 0.0),
        subject("synthetic_b", 1.08, 0.015),
    ];
    let organs = reals[0].subject.organs.len();
    assert_eq!(organs, 5, "every synthetic organ is meshed");
    let protocol = Protocol {
        virtual_per_subject: 5,
        virtual_training: 3,
        ..Protocol::default()
    };
    let out = run(&reals, &[], &protocol, |_| {}).unwrap();
    assert!(out.skipped.is_empty(), "{:?}", out.skipped);

    // Two leave-one-out priors, each trained without its subject, on the other and its
    // virtual subjects, with the other as the reference; then the virtual split.
    assert_eq!(out.priors.len(), 3);
    for (p, held) in out.priors.iter().zip(["synthetic_a", "synthetic_b"]) {
        assert!(p.label.contains(held));
        assert_ne!(p.reference, held);
        assert_eq!(p.training_subjects, 1 + protocol.virtual_per_subject);
    }
    assert_eq!(
        out.priors[2].training_subjects,
        2 * (1 + protocol.virtual_training)
    );

    // Every case-organ pair is scored by the five methods. A leave-one-out fold has one
    // real subject, where within-subject pooling is the pooled fit; the virtual split has
    // two, so SAMe is also scored pooled (the ablation), and the oracle there too.
    let count = |split: Split| out.records.iter().filter(|r| r.split == split).count();
    let held_out = 2 * (protocol.virtual_per_subject - protocol.virtual_training);
    assert_eq!(count(Split::LeaveOneOut), 2 * organs * 5);
    assert_eq!(count(Split::VirtualHeldOut), held_out * organs * 7);
    let pooled = |split: Split| {
        out.records
            .iter()
            .any(|r| r.split == split && r.method == Method::SamePooled)
    };
    assert!(!pooled(Split::LeaveOneOut) && pooled(Split::VirtualHeldOut));
    for r in &out.records {
        let s = r.score;
        assert!(
            s.centroid_error_m.is_finite() && s.centroid_error_m >= 0.0,
            "{r:?}"
        );
        assert!(
            (s.axis_error_m.norm() - s.centroid_error_m).abs() < 1e-12,
            "{r:?}"
        );
        assert!((0.0..=1.0).contains(&s.support_iou), "{r:?}");
        assert!(s.scale_error.is_finite() && s.scale_error >= 0.0, "{r:?}");
        assert_eq!(r.synthetic, r.split == Split::VirtualHeldOut);
        // The liver's 4 targets: the centroid and its 3 landmarks.
        assert_eq!(r.targets, if r.organ.as_str() == "liver" { 4 } else { 0 });
    }

    // The oracle's centroid is the body-warped real centroid, so its error is exactly the
    // norm of the generator's own shift draw for that organ.
    for real in &reals {
        let warped =
            generate_warped(&real.subject, protocol.virtual_per_subject, protocol.seed).unwrap();
        for (s, warp) in warped.iter().skip(protocol.virtual_training) {
            for r in out
                .records
                .iter()
                .filter(|r| r.subject == s.id && r.method == Method::Oracle)
            {
                let shift = warp.organs[&r.organ].shift.norm();
                assert!(
                    (r.score.centroid_error_m - shift).abs() < 1e-9,
                    "{}: {} vs {shift}",
                    r.subject,
                    r.score.centroid_error_m
                );
            }
        }
    }

    // The quality floor.
    let same: Vec<f64> = out
        .records
        .iter()
        .filter(|r| r.method == Method::Same)
        .map(|r| r.score.centroid_error_m)
        .collect();
    let mean = same.iter().sum::<f64>() / same.len() as f64;
    println!(
        "SAMe mean centroid error {:.2} mm over {} pairs (floor {:.1} mm)",
        mean * 1e3,
        same.len(),
        SMOKE_MEAN_CENTROID_ERROR_M * 1e3
    );
    assert!(
        mean < SMOKE_MEAN_CENTROID_ERROR_M,
        "SAMe's mean centroid error {mean} m is over the floor {SMOKE_MEAN_CENTROID_ERROR_M} m"
    );

    let md = report::tables(&out);
    for needle in [
        "Template mean",
        "PCA subspace",
        "Global body-shape-only",
        "Skin-only conditioning",
        "SAMe",
        "Generator oracle",
        "synthetic",
        "Liver target-in-organ inclusion",
        "SAMe, pooled regression",
        "Centroid error of SAMe minus each method",
        "kidney_right",
    ] {
        assert!(md.contains(needle), "{needle} in\n{md}");
    }
    // Seeded and deterministic: the same protocol gives the same records and priors.
    let again = run(&reals, &[], &protocol, |_| {}).unwrap();
    assert_eq!(out.records, again.records);
    let hashes = |r: &same_edge::ari::eval::AriEvalRun| {
        r.priors
            .iter()
            .map(|p| p.sha256.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(hashes(&out), hashes(&again));
}

/// A training-only subject (no phantom) and its virtual subjects train every prior and are
/// never scored.
#[test]
fn training_only_subjects_train_every_prior_unscored() {
    let reals = vec![
        subject("synthetic_a", 1.0, 0.0),
        subject("synthetic_b", 1.08, 0.015),
    ];
    let extra = subject("synthetic_c", 0.95, -0.01).subject;
    let protocol = Protocol {
        virtual_per_subject: 3,
        virtual_training: 2,
        ..Protocol::default()
    };
    let out = run(&reals, std::slice::from_ref(&extra), &protocol, |_| {}).unwrap();
    assert!(out.skipped.is_empty(), "{:?}", out.skipped);
    let n = 1 + protocol.virtual_per_subject;
    assert_eq!(out.priors[0].training_subjects, 2 * n);
    assert_eq!(out.priors[1].training_subjects, 2 * n);
    assert_eq!(
        out.priors[2].training_subjects,
        2 * (1 + protocol.virtual_training) + n
    );
    assert!(
        out.records
            .iter()
            .all(|r| !r.subject.starts_with("synthetic_c")),
        "the training-only subject is not scored"
    );
}

/// Training in two phases through a JSON round trip of the registrations (what the cache of
/// `same train prior` stores) gives the same bytes as training in one go, and a changed
/// regression refits from the same registrations.
#[test]
fn cached_registrations_refit_bit_identically() {
    use same_edge::ari::prior::{self, Registrations};
    use same_edge::ari::recipe;
    use same_edge::ari::regress;
    let real = subject("synthetic_a", 1.0, 0.0).subject;
    let subjects = recipe::with_virtual_population(&[real], 4, recipe::POPULATION_SEED).unwrap();
    let (config, omitted) = recipe::config(
        &subjects,
        "synthetic_a",
        recipe::method(),
        Some(recipe::POPULATION_SEED),
        vec!["synthetic test cohort".into()],
    );
    // No bones in the synthetic phantom: the recipe leaves every bone group out.
    assert_eq!(omitted.bones.len(), 5);
    assert!(omitted.organs.iter().any(|k| k.as_str() == "aorta"));
    let direct = prior::train(&subjects, &config)
        .unwrap()
        .to_bytes()
        .unwrap();
    let registrations = prior::register(&subjects, &config, |_| {}).unwrap();
    let json = serde_json::to_vec(&registrations).unwrap();
    let back: Registrations = serde_json::from_slice(&json).unwrap();
    assert_eq!(back, registrations);
    let refit = prior::fit(&back, &config).unwrap().to_bytes().unwrap();
    assert_eq!(refit, direct);
    let ols = prior::TrainConfig {
        method: regress::Method::Ols,
        ..config
    };
    let changed = prior::fit(&back, &ols).unwrap();
    assert_eq!(changed.method, regress::Method::Ols);
    assert_ne!(changed.to_bytes().unwrap(), direct);
}
