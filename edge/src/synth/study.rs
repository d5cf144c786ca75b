//! The fit-recovery study on synthetic frames: known bodies across the adult range rendered
//! by [`render`](super::render), fitted by [`fit_observation`], and the fitted trunk joints
//! compared with the true ones. Synthetic.
//!
//! The trunk joints are [`TRUNK_JOINTS`]; the error of a case is the median over them of
//! the distance between the fitted and the true posed joint heads, in `camera`.

use same_schemas::stats::median;
use std::time::Instant;

use same_schemas::Envelope;

use super::{SceneOptions, Sex, SubjectSpec, SynthError, render, shape_subject};
use crate::body::BodyModel;
use crate::body::fit::{FitOptions, FittedBody, fit_observation};

/// The joints whose error the study reports: the root, the five spine joints, the neck,
/// both hips, clavicles and shoulders.
pub const TRUNK_JOINTS: [&str; 13] = [
    "root",
    "spine05",
    "spine04",
    "spine03",
    "spine02",
    "spine01",
    "neck01",
    "upperleg01.L",
    "upperleg01.R",
    "clavicle.L",
    "clavicle.R",
    "upperarm01.L",
    "upperarm01.R",
];

/// The two conditions of the issue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Condition {
    /// 1 mm depth noise, no missing depth, exact detector, no keypoint noise, no occluder.
    Clean,
    /// [`SceneOptions::hard`]: 10 mm keypoint noise (per axis), 2 px detector noise, 20 %
    /// missing depth, 3 mm depth noise, the left arm occluded.
    Hard,
}

impl Condition {
    pub fn as_str(self) -> &'static str {
        match self {
            Condition::Clean => "clean",
            Condition::Hard => "hard",
        }
    }

    /// The scene options of the condition with `seed`.
    pub fn scene(self, seed: u64) -> SceneOptions {
        match self {
            Condition::Clean => SceneOptions {
                seed,
                ..SceneOptions::default()
            },
            Condition::Hard => SceneOptions::hard(seed),
        }
    }
}

/// One case: a subject, a condition and a seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub subject: SubjectSpec,
    pub condition: Condition,
    pub seed: u64,
}

/// What a case gave.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseResult {
    pub case: Case,
    /// Stature (m) and BMI (kg/m²) the model reached for the subject.
    pub height_m: f64,
    pub bmi: f64,
    /// Median and largest trunk-joint error of the fit to keypoints and skin, metres.
    pub median_m: f64,
    pub max_m: f64,
    /// Median trunk-joint error of the fit to the keypoints alone, metres.
    pub keypoints_only_median_m: f64,
    /// The effective weight the subject needed (beyond `[0, 1]`: extrapolated).
    pub effective_weight: f64,
    /// Fitted minus true height and weight macros.
    pub height_macro_error: f64,
    pub weight_macro_error: f64,
    /// Wall time of the fit with skin terms, seconds.
    pub fit_s: f64,
}

/// BMI from which the study's subjects have the maximal muscle macro (a heavier build:
/// MakeHuman's heaviest bodies need both weight and muscle).
pub const HEAVY_BMI: f64 = 28.0;

/// A study subject: muscle 1 from [`HEAVY_BMI`], else 0.5; default age and proportions.
pub fn subject(sex: Sex, height_m: f64, bmi: f64) -> SubjectSpec {
    SubjectSpec {
        muscle: if bmi >= HEAVY_BMI { 1.0 } else { 0.5 },
        ..SubjectSpec::new(sex, height_m, bmi)
    }
}

/// Age macros the grid cycles through (25 to about 45 years); the fit keeps age at ½.
pub const GRID_AGES: [f64; 4] = [0.5, 0.55, 0.6, 0.65];
/// Proportions macros the grid cycles through; the fit keeps proportions at ½.
pub const GRID_PROPORTIONS: [f64; 4] = [0.5, 0.4, 0.6, 0.55];

/// The grid of subjects ([`subject`]): both sexes, each stature of `heights_m` with each
/// BMI of `bmis`; the `i`-th subject has age `GRID_AGES[i % 4]` and proportions
/// `GRID_PROPORTIONS[(i / 4) % 4]`, shape the fit cannot produce.
pub fn grid(heights_m: &[f64], bmis: &[f64]) -> Vec<SubjectSpec> {
    let mut out = Vec::new();
    for sex in [Sex::Female, Sex::Male] {
        for &h in heights_m {
            for &b in bmis {
                let i = out.len();
                out.push(SubjectSpec {
                    age: GRID_AGES[i % 4],
                    proportions: GRID_PROPORTIONS[(i / 4) % 4],
                    ..subject(sex, h, b)
                });
            }
        }
    }
    out
}

/// Median and maximum trunk-joint error of `fitted` against `truth` (model joint order).
pub fn trunk_error(
    model: &BodyModel,
    fitted: &FittedBody<'_>,
    truth: &[nalgebra::Point3<f64>],
) -> Result<(f64, f64), SynthError> {
    let heads = fitted.joint_heads()?;
    let mut errors = Vec::with_capacity(TRUNK_JOINTS.len());
    for name in TRUNK_JOINTS {
        let j = model
            .joint_index(name)
            .ok_or_else(|| SynthError::Scene(format!("no joint `{name}`")))?;
        errors.push((heads[j] - truth[j]).norm());
    }
    let median = median(errors.iter().copied())
        .ok_or_else(|| SynthError::Scene("no trunk joints".into()))?;
    Ok((median, errors.iter().copied().fold(0.0, f64::max)))
}

/// Renders, fits (keypoints alone, then keypoints and skin) and scores one case.
pub fn run_case(
    model: &BodyModel,
    case: &Case,
    options: &FitOptions,
    envelope: &Envelope,
) -> Result<CaseResult, SynthError> {
    let subject = shape_subject(model, &case.subject)?;
    let frame = render(model, &subject, &case.condition.scene(case.seed))?;
    let observation = frame.to_observation(envelope.clone());
    let mut keypoints_only = observation.clone();
    keypoints_only.skin = None;
    let kp = fit_observation(model, &keypoints_only, options)?;
    let (kp_median, _) = trunk_error(model, &kp, &frame.truth.joint_heads)?;
    let t = Instant::now();
    let fitted = fit_observation(model, &observation, options)?;
    let fit_s = t.elapsed().as_secs_f64();
    let (median_m, max_m) = trunk_error(model, &fitted, &frame.truth.joint_heads)?;
    let m = fitted.macros();
    Ok(CaseResult {
        case: *case,
        height_m: subject.height_m,
        bmi: subject.bmi,
        median_m,
        max_m,
        keypoints_only_median_m: kp_median,
        effective_weight: subject.effective_weight,
        height_macro_error: m.height - subject.macros.height,
        weight_macro_error: m.weight - subject.effective_weight,
        fit_s,
    })
}

/// A Markdown table of the results, one row per case, then the medians per condition.
pub fn table(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "| sex | age, proportions | height (req → reached) m | BMI (req → reached) | condition | trunk median mm | trunk max mm | keypoints-only median mm | effective weight | Δheight macro | Δweight macro | fit s |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        s += &format!(
            "| {} | {:.2}, {:.2} | {:.2} → {:.3} | {:.0} → {:.1} | {} | {:.1} | {:.1} | {:.1} | {:.2} | {:+.3} | {:+.3} | {:.2} |\n",
            r.case.subject.sex.as_str(),
            r.case.subject.age,
            r.case.subject.proportions,
            r.case.subject.height_m,
            r.height_m,
            r.case.subject.bmi,
            r.bmi,
            r.case.condition.as_str(),
            r.median_m * 1e3,
            r.max_m * 1e3,
            r.keypoints_only_median_m * 1e3,
            r.effective_weight,
            r.height_macro_error,
            r.weight_macro_error,
            r.fit_s,
        );
    }
    for c in [Condition::Clean, Condition::Hard] {
        let of: Vec<&CaseResult> = results.iter().filter(|r| r.case.condition == c).collect();
        if of.is_empty() {
            continue;
        }
        s += &format!(
            "\n**{}** ({} cases): median of the per-case trunk medians {:.1} mm (keypoints only {:.1} mm); worst case median {:.1} mm.\n",
            c.as_str(),
            of.len(),
            median(of.iter().map(|r| r.median_m)).unwrap_or(0.0) * 1e3,
            median(of.iter().map(|r| r.keypoints_only_median_m)).unwrap_or(0.0) * 1e3,
            of.iter().map(|r| r.median_m).fold(0.0, f64::max) * 1e3,
        );
    }
    s
}
