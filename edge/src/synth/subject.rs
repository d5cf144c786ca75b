//! Synthetic subjects: a sex, a stature and a BMI turned into MakeHuman macro parameters.
//!
//! Stature is the vertical extent of the rest skin ([`ShapedBody::stature`]); mass is the
//! volume enclosed by the skin mesh times [`BODY_DENSITY_KG_M3`]; BMI is mass over stature
//! squared. The height and weight macros are solved for by a damped Newton iteration with
//! finite differences, boxed to `[0, 1]`; gender is 0 (female) or 1 (male), and age, muscle
//! and proportions are the caller's (the fit frees neither age nor proportions: they act as
//! shape "targets the fit does not use"). The macros reach BMI about 16–24 (female) and 19–23
//! (male) at average muscle; beyond, the weight is extrapolated along the model's own weight
//! direction ([`ShapedSubject::shaped`]) up to an effective weight of −1 or 2, and
//! [`ShapedSubject`] says what was reached.

use nalgebra::{Matrix2, Vector2};
use same_schemas::MacroParameters;

use super::SynthError;
use crate::body::{BodyModel, ShapedBody};
use crate::mesh_io::TriMesh;

/// Whole-body density used to turn the skin volume into a mass, kg/m³.
pub const BODY_DENSITY_KG_M3: f64 = 1010.0;

/// Sex of a synthetic subject (MakeHuman gender 0 or 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sex {
    Female,
    Male,
}

impl Sex {
    /// MakeHuman's gender macro.
    pub fn gender(self) -> f64 {
        match self {
            Sex::Female => 0.0,
            Sex::Male => 1.0,
        }
    }

    /// `female` or `male`.
    pub fn as_str(self) -> &'static str {
        match self {
            Sex::Female => "female",
            Sex::Male => "male",
        }
    }
}

impl std::str::FromStr for Sex {
    type Err = SynthError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "female" | "f" => Ok(Sex::Female),
            "male" | "m" => Ok(Sex::Male),
            _ => Err(SynthError::Subject(format!(
                "sex `{s}`: expected `female` or `male`"
            ))),
        }
    }
}

/// What a synthetic subject should be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubjectSpec {
    pub sex: Sex,
    /// Stature, metres.
    pub height_m: f64,
    /// Body-mass index, kg/m².
    pub bmi: f64,
    /// Age, muscle and proportions macros (the fit keeps age and proportions at their
    /// defaults).
    pub age: f64,
    pub muscle: f64,
    pub proportions: f64,
}

impl SubjectSpec {
    /// An adult of `sex`, `height_m` and `bmi` with MakeHuman's default age, muscle and
    /// proportions.
    pub fn new(sex: Sex, height_m: f64, bmi: f64) -> Self {
        SubjectSpec {
            sex,
            height_m,
            bmi,
            age: 0.5,
            muscle: 0.5,
            proportions: 0.5,
        }
    }
}

/// A subject's macros with the stature and BMI they reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapedSubject {
    pub macros: MacroParameters,
    /// The effective weight: `macros.weight` inside `[0, 1]`, or beyond it where the
    /// requested BMI lies outside the model's reach (see [`ShapedSubject::shaped`]).
    pub effective_weight: f64,
    /// Stature reached, metres.
    pub height_m: f64,
    /// BMI reached, kg/m².
    pub bmi: f64,
}

impl ShapedSubject {
    /// The subject of `macros` as they are.
    pub fn from_macros(model: &BodyModel, macros: &MacroParameters) -> Result<Self, SynthError> {
        let (height_m, bmi) = stature_and_bmi(&model.shape(macros)?)?;
        Ok(ShapedSubject {
            macros: *macros,
            effective_weight: macros.weight,
            height_m,
            bmi,
        })
    }

    /// The rest body. Beyond the weight macro's box, the skin is extrapolated linearly along
    /// the model's own weight direction from the nearest bound `b`:
    /// `skin(b) + |w − b| / 0.5 · (skin(b) − skin(½))`, with the rest rig of `b` (bones do
    /// not grow with fat). The fit, whose weight stays in `[0, 1]`, cannot produce it.
    pub fn shaped<'m>(&self, model: &'m BodyModel) -> Result<ShapedBody<'m>, SynthError> {
        let w = self.effective_weight;
        let bound = w.clamp(0.0, 1.0);
        let at_bound = model.shape(&MacroParameters {
            weight: bound,
            ..self.macros
        })?;
        if w == bound {
            return Ok(at_bound);
        }
        let average = model.shape(&MacroParameters {
            weight: 0.5,
            ..self.macros
        })?;
        let k = (w - bound).abs() / 0.5;
        let offsets: Vec<nalgebra::Vector3<f64>> = at_bound
            .skin()
            .iter()
            .zip(average.skin())
            .map(|(b, a)| (b - a) * k)
            .collect();
        Ok(at_bound.displaced(&offsets)?)
    }
}

/// Largest extrapolation of the weight beyond its box (effective weight in `[−1, 2]`).
const MAX_EXTRAPOLATION: f64 = 1.0;

/// Stature (m) and BMI (kg/m²) of a shaped body.
pub fn stature_and_bmi(shaped: &ShapedBody<'_>) -> Result<(f64, f64), SynthError> {
    let mesh = TriMesh::new(
        "synthetic subject",
        shaped.skin(),
        shaped.model().skin_triangles(),
    )
    .map_err(|e| SynthError::Subject(format!("rest skin: {e}")))?;
    let h = shaped.stature();
    Ok((h, mesh.signed_volume() * BODY_DENSITY_KG_M3 / (h * h)))
}

/// Solves for the height macro and the effective weight of `spec` (see the module
/// documentation): one damped Newton iteration over both, the weight extrapolated beyond
/// `[0, 1]` where the BMI needs it.
pub fn shape_subject(model: &BodyModel, spec: &SubjectSpec) -> Result<ShapedSubject, SynthError> {
    for (name, v, lo, hi) in [
        ("height_m", spec.height_m, 1.0, 2.5),
        ("bmi", spec.bmi, 10.0, 60.0),
    ] {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err(SynthError::Subject(format!(
                "{name} = {v} must lie in [{lo}, {hi}]"
            )));
        }
    }
    let lo = Vector2::new(0.0, -MAX_EXTRAPOLATION);
    let hi = Vector2::new(1.0, 1.0 + MAX_EXTRAPOLATION);
    // x = (height macro, effective weight).
    let subject_at = |x: &Vector2<f64>| ShapedSubject {
        macros: MacroParameters {
            gender: spec.sex.gender(),
            age: spec.age,
            muscle: spec.muscle,
            weight: x[1].clamp(0.0, 1.0),
            height: x[0],
            proportions: spec.proportions,
        },
        effective_weight: x[1],
        height_m: 0.0,
        bmi: 0.0,
    };
    let eval = |x: &Vector2<f64>| -> Result<Vector2<f64>, SynthError> {
        let (h, bmi) = stature_and_bmi(&subject_at(x).shaped(model)?)?;
        Ok(Vector2::new(h, bmi))
    };
    let target = Vector2::new(spec.height_m, spec.bmi);
    // Scale the BMI residual so that 1 kg/m² weighs like 1 cm.
    let scale = Vector2::new(1.0, 0.01);
    let mut x = Vector2::new(0.5, 0.5);
    let mut y = eval(&x)?;
    for _ in 0..16 {
        let r = (y - target).component_mul(&scale);
        if r.norm() < 1e-4 {
            break;
        }
        let h = 1e-3;
        let mut jac = Matrix2::zeros();
        for k in 0..2 {
            let mut xk = x;
            xk[k] += if xk[k] + h > hi[k] { -h } else { h };
            let step = xk[k] - x[k];
            let yk = eval(&xk)?;
            jac.set_column(k, &((yk - y).component_mul(&scale) / step));
        }
        let Some(inv) = (jac.transpose() * jac + Matrix2::identity() * 1e-6).try_inverse() else {
            break;
        };
        let dx = inv * jac.transpose() * r;
        let next = (x - dx).zip_zip_map(&lo, &hi, |v, l, u| v.clamp(l, u));
        if next == x {
            break;
        }
        x = next;
        y = eval(&x)?;
    }
    Ok(ShapedSubject {
        height_m: y[0],
        bmi: y[1],
        ..subject_at(&x)
    })
}
