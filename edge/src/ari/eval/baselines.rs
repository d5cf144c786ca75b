//! The methods the ARI evaluation compares (the paper's four baselines beside SAMe), and
//! the generator oracle of the virtual population.
//!
//! Every method places the organ in the test subject's ACS (built from its hips and
//! shoulders) and is trained on exactly the samples the fold's prior keeps (same subjects,
//! same IQR filter, same template and `R̄`), so the methods differ only in what the organ's
//! descriptors `y = [Δc; ℓ]` (ACS axes, metres; log-scales) are conditioned on:
//!
//! * **SAMe**: `Δĉ = f_pos(φ)`, `ℓ̂ = f_scale(φ)` on the organ's own joint subset
//!   ([`Prior::instantiate_organ`]), with the recipe's pooling
//!   ([`crate::ari::recipe::pooling`]).
//! * **SAMe, pooled regression** (an ablation, when the recipe's pooling is within-subject):
//!   the same prior with the paper's pooled regression, every sample counting alike.
//! * **Template mean** (no personalization): `y` = the training mean of `y`.
//! * **PCA subspace** (a generic statistical organ-shape model without subject-specific
//!   anchoring): a point-distribution model of the organ surface (each template vertex's
//!   corresponding point on the training instances after rigid ICP,
//!   [`correspondences`]), in the ACS; with no subject observation its mode coefficients
//!   are zero, so the prediction is the model's mean surface, and its centroid and extent
//!   are those of that surface (not of the scaled template).
//! * **Global body-shape-only** (weak external conditioning from overall habitus): ridge
//!   of `y` on the skin's bounding-box extents in the ACS (breadth, length, depth; 3
//!   features), nothing organ-local.
//! * **Skin-only conditioning** (surface-only conditioning from the torso geometry): ridge
//!   of `y` on the skin's breadth and depth in 1 cm-thick slabs at the ACS heights
//!   [`TORSO_LEVELS_M`] (14 features).
//!
//!   Both skin-conditioned baselines train only on samples whose real subject's skin is not
//!   a partial field of view ([`is_partial_field_of_view`]): a CT slab (the TotalSegmentator
//!   example, and its virtual subjects) has the extents of the slab, not of the body.
//! * **Generator oracle** (virtual subjects only): the real organ carried by the virtual
//!   subject's body warp without its own shift and scale draw: the conditional mean of the
//!   generator given the skeleton, the floor no skeleton-conditioned prior can beat.
//!
//! The ridge penalty and the pooling are the recipe's ([`crate::ari::recipe::RIDGE_LAMBDA`],
//! [`crate::ari::recipe::pooling`]) for all the regressions.

use std::collections::BTreeMap;

use nalgebra::{DVector, Point3, Vector3};
use same_schemas::OrganKey;

use crate::ari::cohort::rig::is_partial_field_of_view;
use crate::ari::cohort::{Subject, Surface};
use crate::ari::decompose::correspondences;
use crate::ari::error::AriError;
use crate::ari::prior::{Registrations, SampleRegistration};
use crate::ari::regress::{DynLinearModel, Method as Regression, Pooling};
use crate::ari::skeleton::Skeleton;
use crate::ari::template::{LANDMARKS, Template};
use crate::ari::{Options, Prior};

/// The ACS heights of the skin-only baseline's slabs, metres above mid-hip.
pub const TORSO_LEVELS_M: [f64; 7] = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
/// Half the thickness of a slab, metres.
pub const SLAB_HALF_M: f64 = 0.005;

/// A method of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    Same,
    /// SAMe's prior refitted with [`Pooling::Pooled`] (an ablation).
    SamePooled,
    TemplateMean,
    PcaSubspace,
    BodyShapeOnly,
    SkinOnly,
    /// The virtual population's generator (synthetic subjects only).
    Oracle,
}

impl Method {
    /// The methods run on every subject, in table order (the paper's).
    pub const COMPARED: [Method; 5] = [
        Method::TemplateMean,
        Method::PcaSubspace,
        Method::BodyShapeOnly,
        Method::SkinOnly,
        Method::Same,
    ];

    pub fn label(self) -> &'static str {
        match self {
            Method::Same => "SAMe",
            Method::SamePooled => "SAMe, pooled regression (paper's)",
            Method::TemplateMean => "Template mean",
            Method::PcaSubspace => "PCA subspace",
            Method::BodyShapeOnly => "Global body-shape-only",
            Method::SkinOnly => "Skin-only conditioning",
            Method::Oracle => "Generator oracle (conditional mean)",
        }
    }
}

/// What a method may observe of a subject: its skeleton and its skin.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub skeleton: Skeleton,
    /// Skin bounding-box extents in the ACS (breadth, length, depth), metres.
    pub habitus: [f64; 3],
    /// Breadth and depth of the skin at each of [`TORSO_LEVELS_M`], metres (0 where the
    /// slab holds no skin).
    pub torso: [f64; 2 * TORSO_LEVELS_M.len()],
}

impl Observation {
    /// The observation of a subject with a complete skeleton and a skin.
    pub fn of(subject: &Subject) -> Result<Self, AriError> {
        let skeleton = subject.skeleton.complete()?;
        let skin = subject.skin.as_ref().ok_or_else(|| AriError::EmptySkin {
            subject: subject.id.clone(),
        })?;
        Ok(Self::from_skin(skeleton, skin))
    }

    fn from_skin(skeleton: Skeleton, skin: &Surface) -> Self {
        let acs = skeleton.acs();
        let local: Vec<Point3<f64>> = skin.vertices().iter().map(|p| acs.to_local(p)).collect();
        let all = extent(local.iter());
        let mut torso = [0.0; 2 * TORSO_LEVELS_M.len()];
        for (i, y) in TORSO_LEVELS_M.iter().enumerate() {
            let e = extent(local.iter().filter(|p| (p.y - y).abs() <= SLAB_HALF_M));
            torso[2 * i] = e.x;
            torso[2 * i + 1] = e.z;
        }
        Observation {
            skeleton,
            habitus: all.into(),
            torso,
        }
    }
}

/// The extent of the box of `points` (zero without points).
fn extent<'a>(points: impl Iterator<Item = &'a Point3<f64>>) -> Vector3<f64> {
    let (lo, hi) = points.fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let e = hi - lo;
    if e.iter().all(|x| x.is_finite()) {
        e
    } else {
        Vector3::zeros()
    }
}

/// A method's predicted organ, `world`.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub centroid: Point3<f64>,
    pub vertices: Vec<Point3<f64>>,
    /// The organ's targets: the centroid, then its landmarks.
    pub targets: Vec<Point3<f64>>,
}

/// The baselines of one organ.
#[derive(Debug, Clone)]
struct OrganBaselines {
    organ: OrganKey,
    mean: DynLinearModel,
    /// The skin-conditioned regressors, `None` when every kept sample's skin is a slab
    /// (the aorta and the IVC of the shipped data, from a CT's partial field of view only).
    body_shape: Option<DynLinearModel>,
    skin: Option<DynLinearModel>,
    /// The point-distribution model's mean surface, ACS, metres (template triangles).
    pdm_mean: Vec<Point3<f64>>,
}

/// The fitted baselines of one fold.
#[derive(Debug, Clone)]
pub struct Baselines {
    organs: Vec<OrganBaselines>,
}

fn descriptors(s: &SampleRegistration) -> DVector<f64> {
    DVector::from_iterator(6, s.delta_c.iter().chain(&s.log_scale).copied())
}

fn split(y: &DVector<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(y[0], y[1], y[2]),
        Vector3::new(y[3], y[4], y[5]),
    )
}

impl Baselines {
    /// Fits every baseline of every registered organ on the samples its prior keeps.
    /// `subjects` and `observations` are the training subjects by id.
    pub fn fit(
        registrations: &Registrations,
        subjects: &BTreeMap<&str, &Subject>,
        observations: &BTreeMap<&str, Observation>,
        lambda: f64,
        pooling: Pooling,
    ) -> Result<Self, AriError> {
        let ridge = Regression::Ridge { lambda };
        // Real subjects whose skin, and so their virtual subjects' skins, is a CT slab.
        let partial: Vec<&str> = subjects
            .values()
            .filter(|s| !s.is_synthetic() && is_partial_field_of_view(s))
            .map(|s| s.id.as_str())
            .collect();
        let mut organs = Vec::new();
        for o in &registrations.organs {
            let context = |message: String| AriError::Training {
                organ: o.organ.as_str().to_owned(),
                message,
            };
            let kept = o.structure.kept();
            let template: Vec<Point3<f64>> = o
                .structure
                .template_vertices
                .iter()
                .map(|p| Point3::from(*p))
                .collect();
            let (mut y, mut none) = (Vec::new(), Vec::new());
            // The skin-conditioned baselines' samples: whole-body skins only.
            let (mut y_skin, mut habitus, mut torso, mut skin_groups) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let mut pdm_sum = vec![Vector3::zeros(); template.len()];
            let groups: Vec<&str> = kept.iter().map(|s| s.real_subject.as_str()).collect();
            for s in &kept {
                let (Some(subject), Some(obs)) = (
                    subjects.get(s.subject.as_str()),
                    observations.get(s.subject.as_str()),
                ) else {
                    return Err(context(format!("no observation of `{}`", s.subject)));
                };
                let surface = subject
                    .organs
                    .get(&o.organ)
                    .ok_or_else(|| context(format!("`{}` lacks it", s.subject)))?;
                let acs = obs.skeleton.acs();
                let local: Vec<Point3<f64>> =
                    surface.vertices().iter().map(|p| acs.to_local(p)).collect();
                for (sum, p) in pdm_sum.iter_mut().zip(correspondences(&template, &local)?) {
                    *sum += p.coords;
                }
                y.push(descriptors(s));
                none.push(DVector::zeros(0));
                if !partial.contains(&s.real_subject.as_str()) {
                    y_skin.push(descriptors(s));
                    habitus.push(DVector::from_column_slice(&obs.habitus));
                    torso.push(DVector::from_column_slice(&obs.torso));
                    skin_groups.push(s.real_subject.as_str());
                }
            }
            let skin_fit = |x: &[DVector<f64>]| {
                (!x.is_empty())
                    .then(|| DynLinearModel::fit_with(x, &y_skin, &skin_groups, ridge, pooling))
                    .transpose()
            };
            let n = kept.len().max(1) as f64;
            organs.push(OrganBaselines {
                organ: o.organ,
                mean: DynLinearModel::fit_with(&none, &y, &groups, ridge, pooling)?,
                body_shape: skin_fit(&habitus)?,
                skin: skin_fit(&torso)?,
                pdm_mean: pdm_sum.iter().map(|s| Point3::from(s / n)).collect(),
            });
        }
        Ok(Baselines { organs })
    }

    /// `method`'s prediction of `organ` for a subject (not [`Method::Oracle`], which needs
    /// the generator: see [`oracle`]). `None` when the fold has no such organ (or, for a
    /// skin-conditioned method, no sample whose skin is not a slab). `prior` is
    /// the prior of [`Method::Same`] or, for [`Method::SamePooled`], its pooled refit.
    pub fn predict(
        &self,
        prior: &Prior,
        method: Method,
        organ: OrganKey,
        obs: &Observation,
    ) -> Result<Option<Prediction>, AriError> {
        let Some(b) = self.organs.iter().find(|b| b.organ == organ) else {
            return Ok(None);
        };
        let options = Options { meshes: true };
        let skeleton = &obs.skeleton;
        let state = match method {
            Method::Same | Method::SamePooled => {
                prior.instantiate_organ(skeleton, organ, options)?
            }
            Method::TemplateMean | Method::BodyShapeOnly | Method::SkinOnly => {
                let (model, x) = match method {
                    Method::TemplateMean => (Some(&b.mean), DVector::zeros(0)),
                    Method::BodyShapeOnly => (
                        b.body_shape.as_ref(),
                        DVector::from_column_slice(&obs.habitus),
                    ),
                    _ => (b.skin.as_ref(), DVector::from_column_slice(&obs.torso)),
                };
                let Some(model) = model else {
                    return Ok(None);
                };
                let y = model.predict(&x);
                let (dc, ls) = split(&y);
                prior.instantiate_organ_from(skeleton, organ, dc, ls, options)?
            }
            Method::PcaSubspace => {
                return Ok(Some(local_prediction(organ, &b.pdm_mean, skeleton)));
            }
            Method::Oracle => return Ok(None),
        };
        let vertices = state
            .mesh
            .as_ref()
            .map(|m| {
                m.vertices
                    .iter()
                    .map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
                    .collect()
            })
            .unwrap_or_default();
        Ok(Some(Prediction {
            centroid: Point3::from(state.centroid),
            vertices,
            targets: state
                .landmarks
                .iter()
                .map(|l| Point3::from(l.position))
                .collect(),
        }))
    }
}

/// A prediction from a surface in the subject's ACS: its vertex centroid and the landmarks
/// of the template rules ([`LANDMARKS`]) applied to it.
fn local_prediction(organ: OrganKey, local: &[Point3<f64>], skeleton: &Skeleton) -> Prediction {
    let acs = skeleton.acs();
    let surface = Template {
        vertices: local.to_vec(),
        triangles: Vec::new(),
    };
    let centroid = crate::ari::decompose::centroid(local);
    let mut targets = vec![acs.to_parent(&centroid)];
    targets.extend(
        LANDMARKS
            .iter()
            .filter(|r| r.organ == organ.as_str())
            .map(|r| acs.to_parent(&surface.landmark(r))),
    );
    Prediction {
        centroid: acs.to_parent(&centroid),
        vertices: local.iter().map(|p| acs.to_parent(p)).collect(),
        targets,
    }
}

/// The generator oracle of a virtual subject: the real subject's `organ` carried by the
/// body warp alone (see the module documentation). `None` when the real subject lacks it.
pub fn oracle(
    real: &Subject,
    warp: &crate::ari::cohort::virtual_population::Warp,
    organ: OrganKey,
    skeleton: &Skeleton,
) -> Option<Prediction> {
    let surface = real.organs.get(&organ)?;
    let acs = skeleton.acs();
    let local: Vec<Point3<f64>> = surface
        .vertices()
        .iter()
        .map(|p| acs.to_local(&warp.body(p)))
        .collect();
    Some(local_prediction(organ, &local, skeleton))
}
