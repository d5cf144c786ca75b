//! Fitting the body model to an observation: 3D keypoints, a skin surface, or both.
//!
//! The energy is the paper's skin-registration objective (Methods, "Canonical representation
//! construction", and Supplementary Methods, "Skin registration"):
//! `E = λ_surf (E_s2m + E_m2s) + λ_j3d Σ_m w_m ρ(‖J_m − p_m‖) + λ_θ E_pose + λ_β ‖β − ½‖²`,
//! over the free macro parameters `β` (default gender, muscle, weight, height), the placement in
//! `world` and the local rotations of a few trunk and limb joints ([`FitOptions::joints`]).
//! `ρ` is the Huber loss; `J_m` the model point of keypoint `m` ([`landmarks`]); `w_m` its
//! confidence. The surface terms and the parameter vector are documented in `objective` and
//! `params`.
//!
//! As in the paper, the fit runs in two stages: keypoints alone first (after a weighted
//! Kabsch alignment of the default body's landmarks), then keypoints and skin together. Each
//! stage alternates correspondence and robust-weight updates with a few Levenberg–Marquardt
//! iterations (forward-difference Jacobian, Marquardt damping, macros boxed to `[0, 1]`).
//! Everything is deterministic: the same inputs give bit-identical outputs.
//!
//! Without keypoints ([`fit_skin`]) the initial rotation comes from
//! [`FitOptions::initial_orientation`]. By default ([`InitialOrientation::PrincipalAxes`])
//! the fit does not assume that the skin is upright: it maps the principal axes of the
//! model's rest skin onto those of the observed skin, tries the four proper rotations that
//! do so (the long axis either way up, the lateral axis either way round), nearest the
//! identity first, runs the whole fit from each and keeps the lowest skin RMSE (ties: the
//! earlier start). One surface round is not enough to choose: front and back differ only
//! after the limbs have moved. A standing CT skin and a supine skin seen from above fit alike,
//! at four times the cost of one fit. The initial translation aligns the
//! bounding-box centres. A skin cut to a partial field of view (a CT slab,
//! [`FitOptions::field_of_view`]) starts instead from the given orientation with the model's
//! mid-hip on an anchor, and its caps and the model outside it leave the surface terms
//! ([`field_of_view`]).

mod error;
pub mod field_of_view;
mod fitted;
pub mod landmarks;
mod lm;
mod objective;
pub mod observation;
mod params;

use nalgebra::{DVector, Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use same_schemas::{FitQuality, Keypoint3d, MacroParameters};

pub use error::FitError;
pub use field_of_view::{CutPlane, FieldOfView};
pub use fitted::FittedBody;
pub use landmarks::{Landmarks, ModelPoint, default_macros};
pub use observation::{ObservedInputs, fit_observation};
pub use params::Macro;

use crate::body::BodyModel;
use crate::mesh_io::TriMesh;
use objective::{KeypointTerm, Objective, ObservedSkin};
use params::Layout;

/// The joints whose local rotation the fit frees by default: the mid spine, the neck, the
/// shoulders, elbows, hips and knees.
pub const DEFAULT_JOINTS: &[&str] = &[
    "spine03",
    "neck01",
    "upperarm01.L",
    "upperarm01.R",
    "lowerarm01.L",
    "lowerarm01.R",
    "upperleg01.L",
    "upperleg01.R",
    "lowerleg01.L",
    "lowerleg01.R",
];

/// Settings of the fit. Distances in metres, angles in radians; weights are dimensionless
/// multipliers of squared metres (keypoints, surface) or of squared parameters (priors).
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Macro parameters the fit changes.
    pub free_macros: Vec<Macro>,
    /// Starting values of the free macros, and the values of the others (age included).
    pub initial_macros: MacroParameters,
    /// Joints whose local rotation is free (model bone names).
    pub joints: Vec<String>,
    /// How to find the body's orientation when there are no keypoints.
    pub initial_orientation: InitialOrientation,
    /// Keypoints below this confidence are ignored.
    pub min_confidence: f64,
    /// Usable keypoints required when keypoints are the only data (or are given at all).
    pub min_keypoints: usize,
    /// `λ_j3d`, per keypoint.
    pub keypoint_weight: f64,
    /// `λ_surf`, multiplying each of the two mean surface terms.
    pub surface_weight: f64,
    /// `λ_β`, per free macro parameter.
    pub shape_prior: f64,
    /// `λ_θ`, per free joint-rotation component.
    pub pose_prior: f64,
    /// Huber threshold of the keypoint distances.
    pub keypoint_huber_m: f64,
    /// Huber threshold of the surface distances.
    pub surface_huber_m: f64,
    /// Closest-point pairs farther apart than this are dropped.
    pub max_correspondence_m: f64,
    /// Every `model_stride`-th model skin vertex enters `E_m2s`.
    pub model_stride: usize,
    /// About this many observed skin vertices (an even stride) enter `E_s2m`.
    pub skin_samples: usize,
    /// Reweighting rounds and LM iterations per round of the keypoint stage.
    pub keypoint_rounds: u32,
    pub keypoint_iterations: u32,
    /// Correspondence rounds and LM iterations per round of the surface stage.
    pub surface_rounds: u32,
    pub surface_iterations: u32,
    /// The camera centre in `world`, for an observation seen by one camera (the origin for
    /// an observation in `camera`). With it, keypoints whose depth is `measured` are read
    /// as points of the visible skin, where the ray from the camera through the model point
    /// first meets the model's skin, and only model vertices facing the camera enter
    /// `E_m2s` (see `objective`). `None`: keypoints are the model points themselves and the
    /// skin is a whole body.
    pub camera_centre: Option<Point3<f64>>,
    /// Free the soft-tissue offset `δ` (see `params`) in the surface stage: bodies heavier
    /// or leaner than the macros reach. Its prior is `λ_β (δ / 20 mm)²`.
    pub inflation: bool,
    /// The partial field of view the observed skin was cut to (a CT slab), or `None` for a
    /// whole body: cap vertices leave `E_s2m`, model vertices outside it leave `E_m2s`, and
    /// a fit without keypoints starts from [`InitialOrientation::Given`] with the model's
    /// mid-hip at [`FieldOfView::mid_hip`] ([`field_of_view`]).
    pub field_of_view: Option<FieldOfView>,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            free_macros: vec![Macro::Gender, Macro::Muscle, Macro::Weight, Macro::Height],
            initial_macros: default_macros(),
            joints: DEFAULT_JOINTS.iter().map(|s| (*s).to_owned()).collect(),
            initial_orientation: InitialOrientation::PrincipalAxes,
            min_confidence: 0.3,
            min_keypoints: 6,
            keypoint_weight: 1.0,
            surface_weight: 1000.0,
            shape_prior: 1e-5,
            pose_prior: 1e-5,
            keypoint_huber_m: 0.03,
            surface_huber_m: 0.01,
            max_correspondence_m: 0.1,
            model_stride: 10,
            skin_samples: 1500,
            keypoint_rounds: 2,
            keypoint_iterations: 15,
            surface_rounds: 6,
            surface_iterations: 5,
            camera_centre: None,
            inflation: true,
            field_of_view: None,
        }
    }
}

/// How a fit without keypoints starts its placement rotation (model → `world`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialOrientation {
    /// Start from this rotation.
    Given(UnitQuaternion<f64>),
    /// Search the rotations that align the principal axes (see the module documentation).
    PrincipalAxes,
}

/// Fits to 3D keypoints alone.
pub fn fit_keypoints<'m>(
    model: &'m BodyModel,
    keypoints: &[Keypoint3d],
    options: &FitOptions,
) -> Result<FittedBody<'m>, FitError> {
    fit(model, keypoints, None, options)
}

/// Fits to a skin surface alone (see the module documentation for the initialisation).
pub fn fit_skin<'m>(
    model: &'m BodyModel,
    skin: &TriMesh,
    options: &FitOptions,
) -> Result<FittedBody<'m>, FitError> {
    fit(model, &[], Some(skin), options)
}

/// Fits to keypoints and, when given, a skin surface, both in `world`.
pub fn fit<'m>(
    model: &'m BodyModel,
    keypoints: &[Keypoint3d],
    skin: Option<&TriMesh>,
    options: &FitOptions,
) -> Result<FittedBody<'m>, FitError> {
    check_options(options)?;
    let landmarks = Landmarks::new(model)?;
    let terms = keypoint_terms(&landmarks, keypoints, options)?;
    if (skin.is_none() || !keypoints.is_empty()) && terms.len() < options.min_keypoints {
        return Err(FitError::TooFewKeypoints {
            usable: terms.len(),
            needed: options.min_keypoints,
        });
    }
    let observed = skin.map(|s| observed_skin(s, options)).transpose()?;
    let joints = options
        .joints
        .iter()
        .map(|name| {
            model
                .joint_index(name)
                .ok_or_else(|| FitError::Options(format!("no joint `{name}`")))
        })
        .collect::<Result<Vec<_>, _>>()?;

    let rest = model.shape(&options.initial_macros)?;
    let starts: Vec<(UnitQuaternion<f64>, Vector3<f64>)> = if terms.is_empty() {
        let Some(s) = skin else {
            return Err(FitError::TooFewKeypoints {
                usable: 0,
                needed: options.min_keypoints,
            });
        };
        match &options.field_of_view {
            // A partial field of view: the given orientation, the model's mid-hip on the
            // anchor (see `field_of_view`).
            Some(fov) => {
                let InitialOrientation::Given(r) = options.initial_orientation else {
                    return Err(FitError::FieldOfView(
                        "a partial field of view has no principal axes of the body: give \
                         the initial orientation"
                            .into(),
                    ));
                };
                let heads = ["upperleg01.L", "upperleg01.R"].map(|name| {
                    model
                        .joint_index(name)
                        .map(|j| rest.rest_joints()[j].head)
                        .ok_or_else(|| FitError::Options(format!("no joint `{name}`")))
                });
                let [left, right] = heads;
                let model_mid_hip = nalgebra::center(&left?, &right?);
                vec![(r, fov.mid_hip().coords - r * model_mid_hip.coords)]
            }
            None => {
                let rotations = match options.initial_orientation {
                    InitialOrientation::Given(r) => vec![r],
                    // A flat or collinear skin has no principal frame: start upright.
                    InitialOrientation::PrincipalAxes => {
                        principal_alignments(rest.skin(), s.vertices())
                            .unwrap_or_else(|| vec![UnitQuaternion::identity()])
                    }
                };
                let model_centre = box_centre(rest.skin());
                let skin_centre = box_centre(s.vertices());
                rotations
                    .into_iter()
                    .map(|r| (r, skin_centre.coords - r * model_centre.coords))
                    .collect()
            }
        }
    } else {
        let heads: Vec<Point3<f64>> = rest.rest_joints().iter().map(|j| j.head).collect();
        let model_points: Vec<Point3<f64>> = terms
            .iter()
            .map(|t| match t.point {
                ModelPoint::Joint(j) => heads[j],
                ModelPoint::Midpoint(a, b) => nalgebra::center(&heads[a], &heads[b]),
                ModelPoint::Vertex(v) => rest.skin()[v as usize],
            })
            .collect();
        vec![kabsch(&model_points, &terms)?]
    };
    let layout_from = |base_rotation: UnitQuaternion<f64>| Layout {
        macros: options.free_macros.clone(),
        joints: joints.clone(),
        joint_count: model.joint_count(),
        fixed: options.initial_macros,
        base_rotation,
        inflation: options.inflation && skin.is_some(),
    };
    let mut iterations = 0u32;
    let mut converged = false;
    // The whole fit from each start; keep the lowest skin RMSE (ties: the earlier start).
    let mut best: Option<(f64, Objective<'_, '_>, DVector<f64>)> = None;
    for (base_rotation, translation) in starts {
        let layout = layout_from(base_rotation);
        let mut x = layout.initial(&options.initial_macros, &translation);
        let steps = layout.steps();
        let bounds = layout.bounds();
        let mut stage = Objective::new(
            model,
            layout.clone(),
            options.clone(),
            terms.clone(),
            observed.as_ref(),
        );
        if !terms.is_empty() {
            let mut keypoint_stage =
                Objective::new(model, layout, options.clone(), terms.clone(), None);
            for _ in 0..options.keypoint_rounds {
                keypoint_stage.update_correspondences(&x)?;
                let report = lm::minimise(
                    &mut keypoint_stage,
                    &mut x,
                    &steps,
                    &bounds,
                    options.keypoint_iterations,
                )?;
                iterations += report.iterations;
                converged = report.converged;
            }
            keypoint_stage.pass_posed_mesh(&mut stage);
        }
        let mut rmse = 0.0;
        if stage.has_skin() {
            for _ in 0..options.surface_rounds {
                stage.update_correspondences(&x)?;
                let report = lm::minimise(
                    &mut stage,
                    &mut x,
                    &steps,
                    &bounds,
                    options.surface_iterations,
                )?;
                iterations += report.iterations;
                converged = report.converged;
            }
            rmse = stage.update_correspondences(&x)?.1.unwrap_or(f64::INFINITY);
        }
        if best.as_ref().is_none_or(|(b, _, _)| rmse < *b) {
            best = Some((rmse, stage, x));
        }
    }
    let Some((_, mut stage, x)) = best else {
        return Err(FitError::Options("no initial placement".into()));
    };
    let (keypoint_rmse_m, skin_rmse_m) = stage.update_correspondences(&x)?;
    let quality = FitQuality {
        keypoint_rmse_m,
        skin_rmse_m,
        iterations,
        converged,
    };
    let layout = stage.layout();
    FittedBody::new(
        model,
        layout.macros(&x),
        layout.inflation(&x),
        layout.pose(&x),
        quality,
    )
}

fn check_options(o: &FitOptions) -> Result<(), FitError> {
    let positive = [
        ("keypoint_weight", o.keypoint_weight),
        ("surface_weight", o.surface_weight),
        ("keypoint_huber_m", o.keypoint_huber_m),
        ("surface_huber_m", o.surface_huber_m),
        ("max_correspondence_m", o.max_correspondence_m),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(FitError::Options(format!(
                "{name} = {v} must be finite and > 0"
            )));
        }
    }
    for (name, v) in [("shape_prior", o.shape_prior), ("pose_prior", o.pose_prior)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(FitError::Options(format!(
                "{name} = {v} must be finite and >= 0"
            )));
        }
    }
    if !(0.0..=1.0).contains(&o.min_confidence) {
        return Err(FitError::Options(format!(
            "min_confidence = {} must lie in [0, 1]",
            o.min_confidence
        )));
    }
    if o.min_keypoints < 3 {
        return Err(FitError::Options("min_keypoints must be at least 3".into()));
    }
    if o.model_stride == 0 || o.skin_samples == 0 {
        return Err(FitError::Options(
            "model_stride and skin_samples must be > 0".into(),
        ));
    }
    Ok(())
}

/// Checks the keypoints and keeps those with a model point and enough confidence.
fn keypoint_terms(
    landmarks: &Landmarks,
    keypoints: &[Keypoint3d],
    options: &FitOptions,
) -> Result<Vec<KeypointTerm>, FitError> {
    let mut terms = Vec::new();
    for k in keypoints {
        if !k.position.iter().all(|c| c.is_finite()) {
            return Err(FitError::NonFiniteKeypoint {
                name: k.name,
                field: "position",
            });
        }
        if !k.confidence.is_finite() {
            return Err(FitError::NonFiniteKeypoint {
                name: k.name,
                field: "confidence",
            });
        }
        if !(0.0..=1.0).contains(&k.confidence) {
            return Err(FitError::BadConfidence {
                name: k.name,
                confidence: k.confidence,
            });
        }
        if k.confidence < options.min_confidence || k.confidence == 0.0 {
            continue;
        }
        if let Some(point) = landmarks.get(k.name) {
            terms.push(KeypointTerm {
                point,
                observed: Point3::from(k.position),
                weight: options.keypoint_weight * k.confidence,
                surface: k.depth == same_schemas::DepthStatus::Measured,
            });
        }
    }
    Ok(terms)
}

fn observed_skin<'s>(
    skin: &'s TriMesh,
    options: &FitOptions,
) -> Result<ObservedSkin<'s>, FitError> {
    skin.check_skin_scale(
        std::path::Path::new("observed skin"),
        crate::mesh_io::Units::M,
    )?;
    let n = skin.vertices().len();
    if n < 3 {
        return Err(FitError::SkinTooSmall {
            vertices: n,
            needed: 3,
        });
    }
    let parry = skin
        .to_parry()
        .map_err(|e| FitError::Options(format!("the observed skin cannot be queried: {e}")))?;
    let samples = match &options.field_of_view {
        None => {
            let stride = n.div_ceil(options.skin_samples).max(1);
            (0..n as u32).step_by(stride).collect()
        }
        // The caps are not skin: sample the observed vertices off them.
        Some(fov) => {
            let interior: Vec<u32> = (0..n as u32)
                .filter(|&v| fov.interior(&skin.vertices()[v as usize]))
                .collect();
            if interior.len() < 3 {
                return Err(FitError::FieldOfView(format!(
                    "{} of the {n} observed skin vertices lie off the caps, the fit needs 3",
                    interior.len()
                )));
            }
            let stride = interior.len().div_ceil(options.skin_samples).max(1);
            interior.into_iter().step_by(stride).collect()
        }
    };
    Ok(ObservedSkin {
        mesh: skin,
        parry,
        samples,
    })
}

/// Centre of the bounding box of `points`.
fn box_centre(points: &[Point3<f64>]) -> Point3<f64> {
    let (lo, hi) = points.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    nalgebra::center(&lo, &hi)
}

/// Principal axes of `points` (columns, by decreasing variance, right-handed), or `None`
/// when the two smallest variances do not separate a frame (a flat or collinear cloud).
fn principal_axes(points: &[Point3<f64>]) -> Option<Matrix3<f64>> {
    if points.len() < 4 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n;
    let cov = points
        .iter()
        .map(|p| (p.coords - mean) * (p.coords - mean).transpose())
        .sum::<Matrix3<f64>>()
        / n;
    let eigen = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let values = order.map(|i| eigen.eigenvalues[i]);
    if !(values[2] > 1e-9 * values[0] && values[0] > 0.0) {
        return None;
    }
    let first = eigen.eigenvectors.column(order[0]).into_owned();
    let second = eigen.eigenvectors.column(order[1]).into_owned();
    Some(Matrix3::from_columns(&[
        first,
        second,
        first.cross(&second),
    ]))
}

/// The four proper rotations that map the principal axes of `model` onto those of
/// `observed`: the first two axes each either way, the third following (see the module
/// documentation), by increasing angle from the identity.
fn principal_alignments(
    model: &[Point3<f64>],
    observed: &[Point3<f64>],
) -> Option<Vec<UnitQuaternion<f64>>> {
    let a = principal_axes(model)?;
    let b = principal_axes(observed)?;
    let mut rotations: Vec<UnitQuaternion<f64>> =
        [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            .into_iter()
            .map(|(s1, s2)| {
                let flip = Matrix3::from_diagonal(&Vector3::new(s1, s2, s1 * s2));
                let r = b * flip * a.transpose();
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r))
            })
            .collect();
    // Nearest the upright start first, so that ties keep the body upright.
    rotations.sort_by(|p, q| p.angle().total_cmp(&q.angle()));
    Some(rotations)
}

/// The rigid motion `(R, t)` minimising `Σ w ‖R a + t − b‖²` (weighted Kabsch).
fn kabsch(
    model: &[Point3<f64>],
    terms: &[KeypointTerm],
) -> Result<(UnitQuaternion<f64>, Vector3<f64>), FitError> {
    let total: f64 = terms.iter().map(|t| t.weight).sum();
    if total <= 0.0 {
        return Err(FitError::DegenerateKeypoints("all weights are zero".into()));
    }
    let ca = model
        .iter()
        .zip(terms)
        .map(|(a, t)| a.coords * t.weight)
        .sum::<Vector3<f64>>()
        / total;
    let cb = terms
        .iter()
        .map(|t| t.observed.coords * t.weight)
        .sum::<Vector3<f64>>()
        / total;
    let mut h = Matrix3::zeros();
    for (a, t) in model.iter().zip(terms) {
        h += (a.coords - ca) * (t.observed.coords - cb).transpose() * t.weight;
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(FitError::DegenerateKeypoints(
            "no SVD of the covariance".into(),
        ));
    };
    let mut s = svd.singular_values.as_slice().to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    if !(s[1] > 1e-6 * s[0] && s[0] > 0.0) {
        return Err(FitError::DegenerateKeypoints(
            "the keypoints are collinear or coincident".into(),
        ));
    }
    let mut d = Matrix3::identity();
    if (v_t.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = v_t.transpose() * d * u.transpose();
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok((rotation, cb - rotation * ca))
}

#[cfg(test)]
mod tests;
