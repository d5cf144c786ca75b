//! Prior learning (paper, Methods "Skeleton-conditioned prior learning" and Supplementary
//! Methods) and the versioned prior asset.
//!
//! Per organ `k`: the canonical template (the committed [`TemplateLibrary`] mesh, or the
//! parametric ellipsoid of the organs only the ICRP phantoms have) is placed on the reference
//! subject ([`place_template`]), the joint subset is chosen there
//! ([`JointSubset::nearest`]), the template is registered non-rigidly onto every real subject
//! with the organ and a complete skeleton ([`correspondence`](super::correspondence); a
//! virtual subject's registration is its real subject's carried by the generator's warp,
//! [`carry_registration`]), each registered instance is decomposed
//! ([`decompose_registered`]) and featurised ([`JointSubset::features`]), samples outside
//! the IQR bounds (multiplier [`IQR_MULTIPLIER`]) of the alignment RMSE or of the volume
//! ratio are dropped (only with at least [`IQR_MIN_SAMPLES`] samples), and then
//!
//! * `f_pos`, `f_scale`: linear regressors ([`LinearModel::fit`]);
//! * `σ²_pos = Var_axis(Δc − Δĉ)`, `σ²_scale = Var_axis(ℓ − ℓ̂)` (sample variances, `n − 1`);
//! * `Σ_Δc = Cov(Δc)` (`n − 1`; zero for one sample);
//! * `R̄_k`: the chordal L2 mean of the `R_ik`, `Σ R_i / n` projected onto SO(3) by SVD;
//! * the mean local shape: each registered instance with `R`, `Δc` and `s` taken out,
//!   `Ṽ = c̄ + (Rᵀ(V − t) − c) ⊘ s`, as a quadratic displacement field of the template
//!   ([`ShapeField`], 10 × 3 coefficients, least squares), averaged over the kept samples.
//!   The asset stores the field, not a registered mesh: meshes made from ICRP voxels are not
//!   redistributed, and the template's own mesh comes from the committed library by hash.
//!
//! The skeleton prior ([`BonePrior`], format version 2) is learned the same way for each bone
//! group of [`BONE_GROUPS`](super::bones::BONE_GROUPS) from the cohort's bone labels, on a
//! parametric template fitted to the reference subject ([`ShellParams`]), with every
//! decomposition taken relative to the reference's own. The asset also carries ATI's keypoint
//! baseline ([`KeypointModel`]), calibrated on the same subjects.

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use same_schemas::digest::sha256_hex;
use same_schemas::vocab::{LocationKey, OrganKey};
use serde::{Deserialize, Serialize};

use super::bones::{BoneGroup, ShellParams};
use super::cohort::{Subject, Surface};
use super::correspondence::{self, initial_placement};
use super::decompose::{
    Decomposition, TemplateStats, axis_std, centroid, decompose, decompose_registered, icp,
};
use super::error::AriError;
use super::features::{FEATURE_DIM, JOINTS_PER_ORGAN, JointSubset};
use super::regress::{LinearModel, LinearModelRows, Method, Pooling};
use super::skeleton::{Joint, Skeleton};
use super::template::library::{TEMPLATES_FILE, TemplateLibrary};
use super::template::{Ellipsoid, LANDMARKS, Template};
use crate::ati::baseline::KeypointModel;

/// The asset format name and version this code reads and writes.
pub const FORMAT: &str = "same.ari_prior";
pub const FORMAT_VERSION: u32 = 3;
/// The IQR multiplier of the outlier filter.
pub const IQR_MULTIPLIER: f64 = 1.5;
/// The outlier filter runs only with at least this many samples.
pub const IQR_MIN_SAMPLES: usize = 4;
/// Citation carried by every asset fitted on the ICRP phantoms.
pub const ICRP_CITATION: &str =
    "ICRP, 2009. Adult Reference Computational Phantoms. ICRP Publication 110. Ann. ICRP 39 (2).";

/// How to train.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// The subject whose ACS fixes the templates.
    pub reference: String,
    /// The organs to train, in output order.
    pub organs: Vec<OrganKey>,
    pub method: Method,
    /// How a real subject's synthetic copies enter the regression.
    pub pooling: Pooling,
    /// Recorded in the asset (the seed of the virtual population, if any).
    pub seed: Option<u64>,
    /// Recorded in the asset.
    pub sources: Vec<String>,
    /// The bone groups of the skeleton prior, in output order.
    pub bones: Vec<BoneGroup>,
    /// The organs to calibrate ATI's keypoint baseline for.
    pub baseline_organs: Vec<OrganKey>,
}

/// The feature definition, saved for train-test consistency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureConfig {
    pub joints_per_organ: usize,
    pub dim: usize,
    pub relative_offsets: bool,
    pub pairwise_distances: bool,
    pub angle_cosine: bool,
}

impl FeatureConfig {
    /// The only configuration implemented: [`features`](super::features)' 10-d `φ`.
    pub fn current() -> Self {
        FeatureConfig {
            joints_per_organ: JOINTS_PER_ORGAN,
            dim: FEATURE_DIM,
            relative_offsets: true,
            pairwise_distances: true,
            angle_cosine: true,
        }
    }
}

/// The reference subject's ACS in its cohort frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceAcs {
    pub subject: String,
    /// Metres.
    pub origin: [f64; 3],
    /// Rows `e_x, e_y, e_z` (the paper's `R_ACS`).
    pub rows: [[f64; 3]; 3],
}

/// A landmark carried on a template vertex: the point `c + f (v − c)` of the (registered,
/// instantiated) mesh, `v` its vertex `vertex`, `c` its centroid, `f` the rule's depth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TemplateLandmark {
    pub location: LocationKey,
    pub vertex: u32,
    pub depth: f64,
}

/// A similarity `v ↦ s R v + t` (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Similarity {
    pub scale: f64,
    /// `R`, row-major.
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

impl Similarity {
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        let r = Matrix3::from_fn(|i, j| self.rotation[i][j]);
        Point3::from(r * p.coords * self.scale + Vector3::from(self.translation))
    }
}

/// Where an organ's template `V_temp^local` comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum OrganTemplate {
    /// The organ's mesh of the asset's template library, placed in the reference ACS (or
    /// that of [`OrganPrior::placed_on`]).
    Library {
        placement: Similarity,
        vertices: u32,
        faces: u32,
    },
    /// A parametric template (statistics of the reference subject, no committed mesh).
    Ellipsoid(Ellipsoid),
}

impl OrganTemplate {
    /// The template's mesh in the reference ACS.
    pub fn mesh(&self, organ: OrganKey, library: &TemplateLibrary) -> Result<Template, AriError> {
        match self {
            OrganTemplate::Ellipsoid(e) => Ok(e.mesh()),
            OrganTemplate::Library {
                placement,
                vertices,
                faces,
            } => {
                let t = library.get(organ).ok_or_else(|| {
                    AriError::Asset(format!(
                        "{}: the template library has no mesh for it",
                        organ.as_str()
                    ))
                })?;
                if t.vertices.len() != *vertices as usize || t.triangles.len() != *faces as usize {
                    return Err(AriError::Asset(format!(
                        "{}: the library's template has {} vertices and {} faces, the prior {vertices} and {faces}",
                        organ.as_str(),
                        t.vertices.len(),
                        t.triangles.len()
                    )));
                }
                Ok(Template {
                    vertices: t.vertices.iter().map(|p| placement.apply(p)).collect(),
                    triangles: t.triangles.clone(),
                })
            }
        }
    }
}

/// Terms of the quadratic displacement field of [`ShapeField`].
pub const SHAPE_TERMS: usize = 10;

/// A displacement field on a template: `d(v) = Σ_k C_k b_k(u)`, `u = (v − c̄) ⊘ σ̄` (the
/// template's centroid and per-axis standard deviation) and the quadratic monomials
/// `b = (1, u_x, u_y, u_z, u_x², u_y², u_z², u_x u_y, u_y u_z, u_z u_x)`; `C_k` in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShapeField {
    pub coefficients: [[f64; 3]; SHAPE_TERMS],
}

fn shape_basis(u: &Vector3<f64>) -> [f64; SHAPE_TERMS] {
    [
        1.0,
        u.x,
        u.y,
        u.z,
        u.x * u.x,
        u.y * u.y,
        u.z * u.z,
        u.x * u.y,
        u.y * u.z,
        u.z * u.x,
    ]
}

impl ShapeField {
    pub fn zero() -> Self {
        ShapeField {
            coefficients: [[0.0; 3]; SHAPE_TERMS],
        }
    }

    /// The least-squares field taking `template` to `target` (one point per vertex), with a
    /// vanishing ridge (`10⁻⁹` of the mean diagonal) so that templates on which the monomials
    /// are dependent (an ellipsoid: `Σ u_a² = 3`) still give one answer; zero when the system
    /// cannot be solved.
    pub fn fit(template: &[Point3<f64>], target: &[Point3<f64>]) -> Self {
        let stats = TemplateStats::of(template);
        let mut a = nalgebra::SMatrix::<f64, SHAPE_TERMS, SHAPE_TERMS>::zeros();
        let mut b = nalgebra::SMatrix::<f64, SHAPE_TERMS, 3>::zeros();
        for (v, w) in template.iter().zip(target) {
            let u = (v - stats.centroid).component_div(&stats.std.add_scalar(1e-12));
            let k = nalgebra::SVector::<f64, SHAPE_TERMS>::from(shape_basis(&u));
            a += k * k.transpose();
            b += k * (w - v).transpose();
        }
        let ridge = 1e-9 * a.trace() / SHAPE_TERMS as f64;
        a += nalgebra::SMatrix::<f64, SHAPE_TERMS, SHAPE_TERMS>::identity() * ridge;
        match a.cholesky() {
            Some(c) => {
                let x = c.solve(&b);
                ShapeField {
                    coefficients: std::array::from_fn(|k| std::array::from_fn(|j| x[(k, j)])),
                }
            }
            None => Self::zero(),
        }
    }

    /// The template displaced by the field.
    pub fn apply(&self, template: &[Point3<f64>]) -> Vec<Point3<f64>> {
        let stats = TemplateStats::of(template);
        template
            .iter()
            .map(|v| {
                let u = (v - stats.centroid).component_div(&stats.std.add_scalar(1e-12));
                let d = shape_basis(&u)
                    .iter()
                    .zip(&self.coefficients)
                    .fold(Vector3::zeros(), |acc, (b, c)| acc + Vector3::from(*c) * *b);
                v + d
            })
            .collect()
    }

    /// The mean of fields (zero for none).
    pub fn mean<'a>(fields: impl IntoIterator<Item = &'a ShapeField>) -> Self {
        let mut sum = [[0.0; 3]; SHAPE_TERMS];
        let mut n = 0usize;
        for f in fields {
            n += 1;
            for (s, c) in sum.iter_mut().zip(&f.coefficients) {
                for j in 0..3 {
                    s[j] += c[j];
                }
            }
        }
        let n = n.max(1) as f64;
        ShapeField {
            coefficients: sum.map(|c| c.map(|x| x / n)),
        }
    }
}

/// The template library a prior was trained with (the committed one by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TemplateLibraryRef {
    pub file: String,
    pub sha256: String,
}

/// What the prior stores for one structure (an organ or a bone group): its template, joint
/// subset, regressors and uncertainties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StructureFit {
    pub joints: JointSubset,
    /// `c(V_temp^local)`, metres.
    pub template_centroid: [f64; 3],
    /// `Std_axis(V_temp^local)`, metres.
    pub template_std: [f64; 3],
    pub position: LinearModelRows,
    pub scale: LinearModelRows,
    /// m².
    pub sigma2_pos: [f64; 3],
    pub sigma2_scale: [f64; 3],
    /// `Σ_Δc`, m², row-major.
    pub sigma_dc: [[f64; 3]; 3],
    /// `R̄_k`, row-major (column convention `R v`: template axes to the subject's ACS).
    pub mean_rotation: [[f64; 3]; 3],
    /// Real subjects behind the samples that were kept.
    pub real_subjects: u32,
    /// Virtual subjects behind the samples that were kept.
    pub virtual_subjects: u32,
    /// Samples the IQR filter removed.
    pub rejected: u32,
}

/// Everything the prior stores for one organ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrganPrior {
    pub organ: OrganKey,
    pub template: OrganTemplate,
    /// The real subject the template was placed on, when the reference lacks the organ (the
    /// first subject with a complete skeleton that has it; the template then lives in that
    /// subject's ACS, which is as canonical as the reference's). `None`: the reference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placed_on: Option<String>,
    /// The mean local shape, as a displacement of the template.
    pub mean_shape: ShapeField,
    /// RMS over the template's vertices of the mean shape's displacement, metres.
    pub mean_shape_rms_m: f64,
    /// Mean bidirectional Chamfer RMS of the kept real subjects' registrations, metres.
    pub registration_chamfer_rms_m: f64,
    #[serde(flatten)]
    pub fit: StructureFit,
    pub landmarks: Vec<TemplateLandmark>,
}

/// Everything the prior stores for one bone group (the skeleton prior): the parametric
/// template's parameters ([`ShellParams`], fitted statistics of the reference subject) beside
/// the fit. Its decompositions are relative to the reference subject's own, so the prior
/// reproduces the fitted template on the reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BonePrior {
    /// A bone key (`same_schemas::is_bone_key`).
    pub bone: String,
    pub shell: ShellParams,
    /// `V_temp^local`, reference ACS, metres.
    pub template_vertices: Vec<[f64; 3]>,
    pub template_triangles: Vec<[u32; 3]>,
    #[serde(flatten)]
    pub fit: StructureFit,
}

/// The prior asset: versioned, self-describing, everything inference needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorAsset {
    pub format: String,
    pub format_version: u32,
    pub citation: Vec<String>,
    pub sources: Vec<String>,
    /// The joint whitelist, in joint-id order.
    pub whitelist: Vec<Joint>,
    pub features: FeatureConfig,
    pub method: Method,
    /// [`Pooling::Pooled`] for assets written before it was recorded.
    #[serde(default)]
    pub pooling: Pooling,
    pub seed: Option<u64>,
    pub reference: ReferenceAcs,
    /// The template library the organs' templates come from (format version 3 on).
    pub templates: TemplateLibraryRef,
    pub organs: Vec<OrganPrior>,
    /// The skeleton prior (format version 2 on).
    pub bones: Vec<BonePrior>,
    /// The keypoint baseline of ATI, calibrated on the same cohort (format version 2 on).
    pub keypoint_baseline: Vec<KeypointModel>,
}

impl PriorAsset {
    /// Canonical bytes (pretty JSON, trailing newline): the same asset gives the same bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, AriError> {
        let mut b = serde_json::to_vec_pretty(self).map_err(|e| AriError::Asset(e.to_string()))?;
        b.push(b'\n');
        Ok(b)
    }

    /// Parses an asset and checks its format, version and feature definition. The version
    /// is read first, so an older asset fails with its version, not a missing field.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AriError> {
        #[derive(Deserialize)]
        struct Header {
            format: String,
            format_version: u32,
        }
        let h: Header =
            serde_json::from_slice(bytes).map_err(|e| AriError::Asset(e.to_string()))?;
        if h.format != FORMAT || h.format_version != FORMAT_VERSION {
            return Err(AriError::Asset(format!(
                "format {} v{}, expected {FORMAT} v{FORMAT_VERSION} (retrain it with `same train prior`)",
                h.format, h.format_version
            )));
        }
        let a: PriorAsset =
            serde_json::from_slice(bytes).map_err(|e| AriError::Asset(e.to_string()))?;
        if a.format != FORMAT || a.format_version != FORMAT_VERSION {
            return Err(AriError::Asset(format!(
                "format {} v{}, expected {FORMAT} v{FORMAT_VERSION}",
                a.format, a.format_version
            )));
        }
        if a.whitelist != Joint::ALL || a.features != FeatureConfig::current() {
            return Err(AriError::Asset(
                "the asset's joint whitelist or feature definition differs from this build's"
                    .into(),
            ));
        }
        Ok(a)
    }
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// The IQR keep-mask of `values` (quartiles by linear interpolation).
pub fn iqr_keep(values: &[f64], multiplier: f64) -> Vec<bool> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let h = p * (sorted.len() - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
    };
    let (q1, q3) = (q(0.25), q(0.75));
    let (lo, hi) = (q1 - multiplier * (q3 - q1), q3 + multiplier * (q3 - q1));
    values.iter().map(|v| (lo..=hi).contains(v)).collect()
}

/// The chordal L2 mean of rotations: `Σ R_i / n` projected onto SO(3).
pub fn chordal_mean(rotations: &[Rotation3<f64>]) -> Rotation3<f64> {
    let m = rotations
        .iter()
        .fold(Matrix3::zeros(), |acc, r| acc + r.matrix())
        / rotations.len().max(1) as f64;
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let d = (u * v_t).determinant().signum();
            Rotation3::from_matrix_unchecked(
                u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t,
            )
        }
        _ => Rotation3::identity(),
    }
}

fn sample_variance(v: &[Vector3<f64>]) -> Vector3<f64> {
    if v.len() < 2 {
        return Vector3::zeros();
    }
    let mean = v.iter().sum::<Vector3<f64>>() / v.len() as f64;
    v.iter().fold(Vector3::zeros(), |acc, x| {
        acc + (x - mean).component_mul(&(x - mean))
    }) / (v.len() - 1) as f64
}

fn covariance(v: &[Vector3<f64>]) -> Matrix3<f64> {
    if v.len() < 2 {
        return Matrix3::zeros();
    }
    let mean = v.iter().sum::<Vector3<f64>>() / v.len() as f64;
    v.iter().fold(Matrix3::zeros(), |acc, x| {
        acc + (x - mean) * (x - mean).transpose()
    }) / (v.len() - 1) as f64
}

/// One subject's sample of a structure, as registered: everything the fit needs from it.
/// Cached by `same train prior`, so every value is stored exactly (JSON round-trips `f64`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRegistration {
    pub subject: String,
    /// The real subject behind it (its own id for a real subject).
    pub real_subject: String,
    pub synthetic: bool,
    /// The whitelist joints in the cohort frame, [`Joint::ALL`] order, metres.
    pub joints: [[f64; 3]; 6],
    /// `Δc`, ACS axes, metres.
    pub delta_c: [f64; 3],
    /// `R_ik`, row-major.
    pub rotation: [[f64; 3]; 3],
    pub log_scale: [f64; 3],
    /// RMSE of the rigid alignment, metres.
    pub rmse: f64,
    /// Organs: the canonical shape of the registered instance as a displacement of the
    /// template (`None` for bone groups, which are not registered non-rigidly).
    pub shape: Option<ShapeField>,
    /// Organs: the registration's bidirectional Chamfer RMS, metres (`None` when carried
    /// from the real subject, and for bone groups).
    pub chamfer_rms: Option<f64>,
}

impl SampleRegistration {
    fn new(subject: &Subject, skeleton: &Skeleton, d: &Decomposition) -> Self {
        SampleRegistration {
            subject: subject.id.clone(),
            real_subject: subject.real_id().to_owned(),
            synthetic: subject.is_synthetic(),
            joints: (*skeleton.joints()).map(<[f64; 3]>::from),
            delta_c: d.delta_c.into(),
            rotation: rows(d.rotation.matrix()),
            log_scale: d.log_scale.into(),
            rmse: d.rmse,
            shape: None,
            chamfer_rms: None,
        }
    }

    /// The sample's skeleton (checked again; a cached file could have been edited).
    pub fn skeleton(&self) -> Result<Skeleton, AriError> {
        Skeleton::new(self.joints.map(Point3::from))
    }

    /// The decomposition `{Δc, R, ℓ}` and its RMSE.
    pub fn decomposition(&self) -> Decomposition {
        Decomposition {
            delta_c: Vector3::from(self.delta_c),
            rotation: Rotation3::from_matrix_unchecked(Matrix3::from_fn(|i, j| {
                self.rotation[i][j]
            })),
            log_scale: Vector3::from(self.log_scale),
            rmse: self.rmse,
        }
    }
}

/// The registration of one structure (an organ or a bone group): its template in the
/// reference ACS and the decomposition of every subject that has it, in subject order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StructureRegistration {
    pub name: String,
    /// `V_temp^local`, reference ACS, metres.
    pub template_vertices: Vec<[f64; 3]>,
    pub template_triangles: Vec<[u32; 3]>,
    pub samples: Vec<SampleRegistration>,
}

impl StructureRegistration {
    fn template_points(&self) -> Vec<Point3<f64>> {
        self.template_vertices
            .iter()
            .map(|p| Point3::from(*p))
            .collect()
    }

    /// The samples the IQR filter keeps (on the alignment RMSE and the volume ratio, with
    /// at least [`IQR_MIN_SAMPLES`] samples), in order.
    pub fn kept(&self) -> Vec<&SampleRegistration> {
        let all: Vec<&SampleRegistration> = self.samples.iter().collect();
        if all.len() < IQR_MIN_SAMPLES {
            return all;
        }
        let d: Vec<Decomposition> = all.iter().map(|s| s.decomposition()).collect();
        let rmse = iqr_keep(
            &d.iter().map(|d| d.rmse).collect::<Vec<_>>(),
            IQR_MULTIPLIER,
        );
        let volume = iqr_keep(
            &d.iter()
                .map(Decomposition::volume_ratio)
                .collect::<Vec<_>>(),
            IQR_MULTIPLIER,
        );
        all.into_iter()
            .zip(rmse.iter().zip(&volume))
            .filter(|(_, (a, b))| **a && **b)
            .map(|(s, _)| s)
            .collect()
    }
}

/// A registered organ: where its template comes from and its landmarks' vertices beside
/// the structure (whose `template_vertices` are the placed template).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrganRegistration {
    pub organ: OrganKey,
    pub template: OrganTemplate,
    /// See [`OrganPrior::placed_on`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placed_on: Option<String>,
    pub landmarks: Vec<TemplateLandmark>,
    #[serde(flatten)]
    pub structure: StructureRegistration,
}

/// A registered bone group: the fitted parametric template's parameters beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoneRegistration {
    pub shell: ShellParams,
    #[serde(flatten)]
    pub structure: StructureRegistration,
}

/// The keypoint-baseline samples of one organ: skeleton joints and the organ's vertex
/// centroid, cohort frame, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointSamples {
    pub organ: OrganKey,
    pub samples: Vec<([[f64; 3]; 6], [f64; 3])>,
}

/// The registration phase of training ([`register`]): templates, decompositions and
/// keypoint samples. Everything after it ([`fit`]) is cheap, so a change of regression
/// (method, penalty, features, outlier filter) refits from these in seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Registrations {
    pub reference: String,
    pub templates: TemplateLibraryRef,
    /// The reference subject's joints in its cohort frame, [`Joint::ALL`] order, metres.
    pub reference_joints: [[f64; 3]; 6],
    pub organs: Vec<OrganRegistration>,
    pub bones: Vec<BoneRegistration>,
    pub keypoints: Vec<KeypointSamples>,
}

impl Registrations {
    /// The reference skeleton.
    pub fn reference_skeleton(&self) -> Result<Skeleton, AriError> {
        Skeleton::new(self.reference_joints.map(Point3::from))
    }

    /// The registration of `organ`, if it was trained.
    pub fn organ(&self, organ: OrganKey) -> Option<&StructureRegistration> {
        self.organs
            .iter()
            .find(|o| o.organ == organ)
            .map(|o| &o.structure)
    }
}

/// The training error of structure `name`, keeping its message.
fn in_context(name: &str) -> impl Fn(AriError) -> AriError + '_ {
    move |e| match e {
        AriError::Training { message, .. } => AriError::Training {
            organ: name.to_owned(),
            message,
        },
        other => other,
    }
}

fn local_vertices(surface: &Surface, skeleton: &Skeleton) -> Vec<Point3<f64>> {
    surface
        .vertices()
        .iter()
        .map(|p| skeleton.acs().to_local(p))
        .collect()
}

/// Decomposes one structure of every subject that has it against `template`. `surface`
/// picks the structure's surface of a subject; `relative_to` (bones) is the reference's own
/// decomposition, which every sample is expressed relative to (`Δc − Δc_ref`,
/// `ℓ − ℓ_ref`, `R R_refᵀ`).
fn register_structure(
    name: &str,
    template: &Template,
    subjects: &[(&Subject, Skeleton)],
    surface: impl Fn(&Subject) -> Option<&Surface>,
    relative_to: Option<&Decomposition>,
) -> Result<StructureRegistration, AriError> {
    let context = in_context(name);
    let stats = TemplateStats::of(&template.vertices);
    let mut samples = Vec::new();
    for (subject, skeleton) in subjects {
        let Some(surface) = surface(subject) else {
            continue;
        };
        let instance = local_vertices(surface, skeleton);
        let mut d = decompose(&template.vertices, &stats, &instance).map_err(&context)?;
        if let Some(r) = relative_to {
            d.delta_c -= r.delta_c;
            d.log_scale -= r.log_scale;
            d.rotation *= r.rotation.inverse();
        }
        samples.push(SampleRegistration::new(subject, skeleton, &d));
    }
    if samples.is_empty() {
        return Err(context(AriError::Training {
            organ: String::new(),
            message: "no subject has it".into(),
        }));
    }
    Ok(StructureRegistration {
        name: name.to_owned(),
        template_vertices: template.vertices.iter().map(|p| [p.x, p.y, p.z]).collect(),
        template_triangles: template.triangles.clone(),
        samples,
    })
}

/// Filters and regresses one registered structure.
fn fit_structure(
    registration: &StructureRegistration,
    reference_skeleton: &Skeleton,
    method: Method,
    pooling: Pooling,
) -> Result<StructureFit, AriError> {
    let context = in_context(&registration.name);
    let template = registration.template_points();
    let stats = TemplateStats::of(&template);
    let joints = JointSubset::nearest(reference_skeleton, &stats.centroid);
    let kept = registration.kept();
    let mut x = Vec::with_capacity(kept.len());
    let mut d = Vec::with_capacity(kept.len());
    for s in &kept {
        x.push(joints.features(&s.skeleton()?));
        d.push(s.decomposition());
    }
    let dc: Vec<Vector3<f64>> = d.iter().map(|d| d.delta_c).collect();
    let ls: Vec<Vector3<f64>> = d.iter().map(|d| d.log_scale).collect();
    let groups: Vec<&str> = kept.iter().map(|s| s.real_subject.as_str()).collect();
    let position = LinearModel::fit(&x, &dc, &groups, method, pooling).map_err(&context)?;
    let scale = LinearModel::fit(&x, &ls, &groups, method, pooling).map_err(&context)?;
    let residual = |m: &LinearModel, y: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
        x.iter().zip(y).map(|(xi, yi)| yi - m.predict(xi)).collect()
    };
    let mean_rotation = chordal_mean(&d.iter().map(|d| d.rotation).collect::<Vec<_>>());
    // A virtual subject counts toward the real subject it was made from.
    let mut real: Vec<&str> = kept.iter().map(|s| s.real_subject.as_str()).collect();
    real.sort_unstable();
    real.dedup();
    let virtual_subjects = kept.iter().filter(|s| s.synthetic).count();
    Ok(StructureFit {
        joints,
        template_centroid: stats.centroid.into(),
        template_std: stats.std.into(),
        position: (&position).into(),
        scale: (&scale).into(),
        sigma2_pos: sample_variance(&residual(&position, &dc)).into(),
        sigma2_scale: sample_variance(&residual(&scale, &ls)).into(),
        sigma_dc: rows(&covariance(&dc)),
        mean_rotation: rows(mean_rotation.matrix()),
        real_subjects: real.len() as u32,
        virtual_subjects: virtual_subjects as u32,
        rejected: (registration.samples.len() - kept.len()) as u32,
    })
}

/// Places a library template on an organ surface (`local`: its vertices in the subject's
/// ACS): centroid onto the surface's, scaled to its RMS radius `‖Std_axis‖`, then rigid ICP.
pub fn place_template(template: &Template, local: &[Point3<f64>]) -> Result<Similarity, AriError> {
    let (ct, cs) = (centroid(&template.vertices), centroid(local));
    let scale = axis_std(local).norm() / axis_std(&template.vertices).norm().max(1e-12);
    let scaled: Vec<Point3<f64>> = template
        .vertices
        .iter()
        .map(|v| cs + (v - ct) * scale)
        .collect();
    let (rigid, _) = icp(&scaled, local)?;
    // R (c_s + s (v − c_t)) + t = s R v + R (c_s − s c_t) + t.
    let r = rigid.rotation;
    Ok(Similarity {
        scale,
        rotation: rows(r.matrix()),
        translation: (r * (cs.coords - ct.coords * scale) + rigid.translation).into(),
    })
}

/// Largest residual, metres, for which [`carry_registration`] accepts the fitted warp.
pub const CARRY_TOLERANCE_M: f64 = 1e-7;

/// A real subject's registration carried onto a virtual subject made from it: the affine map
/// that takes the real organ surface onto the virtual one vertex by vertex (the virtual
/// population's warp, body scale then the organ's own, is affine per organ) applied to the
/// registered vertices. `None` when the surfaces are not paired vertex by vertex or no affine
/// map fits within [`CARRY_TOLERANCE_M`], so the caller registers afresh.
pub fn carry_registration(
    real: &[Point3<f64>],
    virtual_: &[Point3<f64>],
    registered: &[Point3<f64>],
) -> Option<Vec<Point3<f64>>> {
    if real.len() != virtual_.len() || real.len() < 4 {
        return None;
    }
    let (cr, cv) = (centroid(real), centroid(virtual_));
    let (mut pp, mut qp) = (Matrix3::zeros(), Matrix3::zeros());
    for (p, q) in real.iter().zip(virtual_) {
        let (a, b) = (p - cr, q - cv);
        pp += a * a.transpose();
        qp += b * a.transpose();
    }
    let a = qp * pp.try_inverse()?;
    let map = |p: &Point3<f64>| cv + a * (p - cr);
    let exact = real
        .iter()
        .zip(virtual_)
        .all(|(p, q)| (map(p) - q).norm() <= CARRY_TOLERANCE_M);
    exact.then(|| registered.iter().map(map).collect())
}

/// The canonical shape of a registered instance: `c̄ + (Rᵀ (v − c(V))) ⊘ s`.
fn canonical(
    registered: &[Point3<f64>],
    d: &Decomposition,
    stats: &TemplateStats,
) -> Vec<Point3<f64>> {
    let c = centroid(registered);
    let s = d.log_scale.map(f64::exp);
    let r_t = d.rotation.inverse();
    registered
        .iter()
        .map(|v| stats.centroid + (r_t * (v - c)).component_div(&s))
        .collect()
}

/// An organ's registration: its template placed on the reference subject, then every
/// subject's dense correspondence and decomposition.
fn register_organ(
    organ: OrganKey,
    library: &TemplateLibrary,
    reference: &Subject,
    reference_skeleton: &Skeleton,
    subjects: &[(&Subject, Skeleton)],
) -> Result<OrganRegistration, AriError> {
    let name = organ.as_str();
    let context = in_context(name);
    // The reference, or the first real subject that has the organ when the reference lacks
    // it (the aorta and the IVC of a cohort whose reference is ICRP AM).
    let (placed_on, (surface, skeleton)) = match reference.organs.get(&organ) {
        Some(surface) => (None, (surface, reference_skeleton)),
        None => subjects
            .iter()
            .filter(|(s, _)| !s.is_synthetic())
            .find_map(|(s, k)| s.organs.get(&organ).map(|o| (Some(s.id.clone()), (o, k))))
            .ok_or_else(|| AriError::Training {
                organ: name.to_owned(),
                message: format!(
                    "neither the reference `{}` nor another real subject has it",
                    reference.id
                ),
            })?,
    };
    let reference_local = local_vertices(surface, skeleton);
    let (source, template) = match library.get(organ) {
        Some(t) => {
            let placement = place_template(t, &reference_local).map_err(&context)?;
            (
                OrganTemplate::Library {
                    placement,
                    vertices: t.vertices.len() as u32,
                    faces: t.triangles.len() as u32,
                },
                Template {
                    vertices: t.vertices.iter().map(|p| placement.apply(p)).collect(),
                    triangles: t.triangles.clone(),
                },
            )
        }
        None => {
            let e = Ellipsoid::of(&reference_local);
            (OrganTemplate::Ellipsoid(e), e.mesh())
        }
    };
    let stats = TemplateStats::of(&template.vertices);
    let landmarks = LANDMARKS
        .iter()
        .filter(|r| r.organ == name)
        .filter_map(|r| {
            Some(TemplateLandmark {
                location: LocationKey::new(r.location)?,
                vertex: template.landmark_vertex(r)? as u32,
                depth: r.depth,
            })
        })
        .collect();
    // Per registered real subject: its id, its organ's local vertices, its registration.
    struct RealRegistration {
        id: String,
        local: Vec<Point3<f64>>,
        registered: Vec<Point3<f64>>,
    }
    let mut real: Vec<RealRegistration> = Vec::new();
    let mut samples = Vec::new();
    for (subject, skeleton) in subjects {
        let Some(surface) = subject.organs.get(&organ) else {
            continue;
        };
        let instance = local_vertices(surface, skeleton);
        let carried = subject.derived_from.as_ref().and_then(|from| {
            real.iter()
                .find(|r| &r.id == from)
                .and_then(|r| carry_registration(&r.local, &instance, &r.registered))
        });
        let (registered, chamfer) = match carried {
            Some(v) => (v, None),
            None => {
                let d0 = decompose(&template.vertices, &stats, &instance).map_err(&context)?;
                let init = initial_placement(&template.vertices, &d0, &centroid(&instance));
                let r = correspondence::register(&init, &template.triangles, &instance);
                if !subject.is_synthetic() {
                    real.push(RealRegistration {
                        id: subject.id.clone(),
                        local: instance,
                        registered: r.vertices.clone(),
                    });
                }
                (r.vertices, Some(r.chamfer_rms))
            }
        };
        let d = decompose_registered(&template.vertices, &stats, &registered).map_err(&context)?;
        let mut sample = SampleRegistration::new(subject, skeleton, &d);
        sample.shape = Some(ShapeField::fit(
            &template.vertices,
            &canonical(&registered, &d, &stats),
        ));
        sample.chamfer_rms = chamfer;
        samples.push(sample);
    }
    if samples.is_empty() {
        return Err(context(AriError::Training {
            organ: String::new(),
            message: "no subject has it".into(),
        }));
    }
    Ok(OrganRegistration {
        organ,
        template: source,
        placed_on,
        landmarks,
        structure: StructureRegistration {
            name: name.to_owned(),
            template_vertices: template.vertices.iter().map(|p| [p.x, p.y, p.z]).collect(),
            template_triangles: template.triangles,
            samples,
        },
    })
}

fn fit_organ(
    registration: &OrganRegistration,
    reference_skeleton: &Skeleton,
    method: Method,
    pooling: Pooling,
) -> Result<OrganPrior, AriError> {
    let structure = &registration.structure;
    let fit = fit_structure(structure, reference_skeleton, method, pooling)?;
    let kept = structure.kept();
    let mean_shape = ShapeField::mean(kept.iter().filter_map(|s| s.shape.as_ref()));
    let template = structure.template_points();
    let displaced = mean_shape.apply(&template);
    let mean_shape_rms_m = (template
        .iter()
        .zip(&displaced)
        .map(|(a, b)| (a - b).norm_squared())
        .sum::<f64>()
        / template.len().max(1) as f64)
        .sqrt();
    let chamfers: Vec<f64> = structure
        .samples
        .iter()
        .filter_map(|s| s.chamfer_rms)
        .collect();
    Ok(OrganPrior {
        organ: registration.organ,
        template: registration.template.clone(),
        placed_on: registration.placed_on.clone(),
        mean_shape,
        mean_shape_rms_m,
        registration_chamfer_rms_m: chamfers.iter().sum::<f64>() / chamfers.len().max(1) as f64,
        fit,
        landmarks: registration.landmarks.clone(),
    })
}

/// One bone group: the parametric template fitted on the reference subject
/// ([`ShellParams::fit`]), then the same decomposition as an organ, relative to the
/// reference.
fn register_bone(
    group: &BoneGroup,
    reference: &Subject,
    reference_skeleton: &Skeleton,
    subjects: &[(&Subject, Skeleton)],
) -> Result<BoneRegistration, AriError> {
    let context = in_context(group.bone);
    let reference_surface = reference
        .bones
        .get(group.bone)
        .ok_or_else(|| AriError::Training {
            organ: group.bone.to_owned(),
            message: format!("the reference `{}` lacks it", reference.id),
        })?;
    let local = local_vertices(reference_surface, reference_skeleton);
    let shell = ShellParams::fit(group, &local)?;
    let (vertices, triangles) = shell.mesh();
    if triangles.is_empty() {
        return Err(context(AriError::Training {
            organ: String::new(),
            message: "the fitted template has no surface".into(),
        }));
    }
    let template = Template {
        vertices,
        triangles,
    };
    let stats = TemplateStats::of(&template.vertices);
    let reference_d = decompose(&template.vertices, &stats, &local).map_err(&context)?;
    let structure = register_structure(
        group.bone,
        &template,
        subjects,
        |s| s.bones.get(group.bone),
        Some(&reference_d),
    )?;
    Ok(BoneRegistration { shell, structure })
}

/// The registration phase of [`train`] with the committed template library: the templates
/// on the reference subject, every subject's dense correspondence and decompositions and the
/// keypoint-baseline samples. Subjects without a complete skeleton are skipped. `progress`
/// is told each structure's name before it is registered.
pub fn register(
    subjects: &[Subject],
    config: &TrainConfig,
    progress: impl FnMut(&str),
) -> Result<Registrations, AriError> {
    register_with_library(subjects, config, &TemplateLibrary::committed()?, progress)
}

/// [`register`] with the organ templates of `library`.
pub fn register_with_library(
    subjects: &[Subject],
    config: &TrainConfig,
    library: &TemplateLibrary,
    mut progress: impl FnMut(&str),
) -> Result<Registrations, AriError> {
    let usable: Vec<(&Subject, Skeleton)> = subjects
        .iter()
        .filter_map(|s| s.skeleton.complete().ok().map(|k| (s, k)))
        .collect();
    let (reference, reference_skeleton) = usable
        .iter()
        .find(|(s, _)| s.id == config.reference)
        .ok_or_else(|| AriError::Training {
            organ: String::new(),
            message: format!(
                "reference `{}` is not a subject with a complete skeleton",
                config.reference
            ),
        })?;
    let mut organs = Vec::with_capacity(config.organs.len());
    for &k in &config.organs {
        progress(k.as_str());
        organs.push(register_organ(
            k,
            library,
            reference,
            reference_skeleton,
            &usable,
        )?);
    }
    let mut bones = Vec::with_capacity(config.bones.len());
    for g in &config.bones {
        progress(g.bone);
        bones.push(register_bone(g, reference, reference_skeleton, &usable)?);
    }
    let keypoints = config
        .baseline_organs
        .iter()
        .map(|&organ| KeypointSamples {
            organ,
            samples: usable
                .iter()
                .filter_map(|(s, k)| {
                    s.organs.get(&organ).map(|surface| {
                        (
                            (*k.joints()).map(<[f64; 3]>::from),
                            centroid(surface.vertices()).into(),
                        )
                    })
                })
                .collect(),
        })
        .collect();
    let committed = sha256_hex(super::template::library::TEMPLATES_V1);
    Ok(Registrations {
        reference: reference.id.clone(),
        templates: TemplateLibraryRef {
            file: if library.sha256() == committed {
                TEMPLATES_FILE.to_owned()
            } else {
                "(not the committed library)".to_owned()
            },
            sha256: library.sha256().to_owned(),
        },
        reference_joints: (*reference_skeleton.joints()).map(<[f64; 3]>::from),
        organs,
        bones,
        keypoints,
    })
}

/// The fit phase of [`train`]: regressors, residual variances, `Σ_Δc`, `R̄` and the keypoint
/// baseline from `registrations`, with `config`'s method, seed and sources.
pub fn fit(registrations: &Registrations, config: &TrainConfig) -> Result<PriorAsset, AriError> {
    let reference_skeleton = registrations.reference_skeleton()?;
    let organs = registrations
        .organs
        .iter()
        .map(|o| fit_organ(o, &reference_skeleton, config.method, config.pooling))
        .collect::<Result<Vec<_>, _>>()?;
    let bones = registrations
        .bones
        .iter()
        .map(|b| {
            Ok(BonePrior {
                bone: b.structure.name.clone(),
                shell: b.shell.clone(),
                template_vertices: b.structure.template_vertices.clone(),
                template_triangles: b.structure.template_triangles.clone(),
                fit: fit_structure(
                    &b.structure,
                    &reference_skeleton,
                    config.method,
                    config.pooling,
                )?,
            })
        })
        .collect::<Result<Vec<_>, AriError>>()?;
    let keypoint_baseline = registrations
        .keypoints
        .iter()
        .map(|k| {
            let samples = k
                .samples
                .iter()
                .map(|(joints, c)| {
                    Ok((
                        Skeleton::new((*joints).map(Point3::from))?,
                        Point3::from(*c),
                    ))
                })
                .collect::<Result<Vec<_>, AriError>>()?;
            KeypointModel::fit(k.organ, &samples)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let acs = reference_skeleton.acs();
    Ok(PriorAsset {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        citation: vec![ICRP_CITATION.into()],
        sources: config.sources.clone(),
        whitelist: Joint::ALL.to_vec(),
        features: FeatureConfig::current(),
        method: config.method,
        pooling: config.pooling,
        seed: config.seed,
        reference: ReferenceAcs {
            subject: registrations.reference.clone(),
            origin: acs.origin.into(),
            rows: rows(&acs.axes.matrix().transpose()),
        },
        templates: registrations.templates.clone(),
        organs,
        bones,
        keypoint_baseline,
    })
}

/// Trains the prior on `subjects` (real and virtual; those without a complete skeleton are
/// skipped): [`register`], then [`fit`]. Organs and bone groups that no usable subject has
/// fail with [`AriError::Training`].
pub fn train(subjects: &[Subject], config: &TrainConfig) -> Result<PriorAsset, AriError> {
    fit(&register(subjects, config, |_| {})?, config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_older_asset_is_rejected_by_its_version() {
        let old = br#"{"format": "same.ari_prior", "format_version": 2, "organs": []}"#;
        let err = PriorAsset::from_bytes(old).unwrap_err().to_string();
        assert!(err.contains("v2") && err.contains("v3"), "{err}");
    }

    #[test]
    fn a_quadratic_displacement_is_recovered() {
        let mut want = ShapeField::zero();
        want.coefficients[2] = [0.001, 0.0, 0.0];
        want.coefficients[4] = [0.0, -0.002, 0.0005];
        want.coefficients[8] = [0.0, 0.0, 0.003];
        // On a lattice the monomials are independent: the coefficients themselves.
        let lattice = crate::ari::decompose::tests::lattice();
        let got = ShapeField::fit(&lattice, &want.apply(&lattice));
        for (g, w) in got.coefficients.iter().zip(&want.coefficients) {
            for j in 0..3 {
                assert!((g[j] - w[j]).abs() < 1e-9, "{got:?}");
            }
        }
        // On an ellipsoid they are not (Σ u² = 3), but the displaced shape still is.
        let (unit, _) = crate::ari::template::icosphere(3);
        let template: Vec<Point3<f64>> = unit
            .iter()
            .map(|u| Point3::new(0.05 * u.x + 0.1, 0.03 * u.y, 0.02 * u.z - 0.2))
            .collect();
        let displaced = want.apply(&template);
        let fitted = ShapeField::fit(&template, &displaced).apply(&template);
        for (a, b) in fitted.iter().zip(&displaced) {
            assert!((a - b).norm() < 1e-9);
        }
        let mean = ShapeField::mean([&want, &ShapeField::zero()]);
        assert!((mean.coefficients[8][2] - 0.0015).abs() < 1e-15);
    }

    #[test]
    fn a_registration_is_carried_by_an_affine_warp_only() {
        let (unit, _) = crate::ari::template::icosphere(2);
        let real: Vec<Point3<f64>> = unit.iter().map(|u| Point3::from(*u * 0.05)).collect();
        let registered: Vec<Point3<f64>> = real.iter().map(|p| p * 0.98).collect();
        let warp = |p: &Point3<f64>| {
            Point3::new(1.1 * p.x + 0.01 * p.y + 0.2, 0.9 * p.y - 0.1, 1.05 * p.z)
        };
        let virtual_: Vec<Point3<f64>> = real.iter().map(warp).collect();
        let carried = carry_registration(&real, &virtual_, &registered).unwrap();
        for (c, r) in carried.iter().zip(&registered) {
            assert!((c - warp(r)).norm() < 1e-12);
        }
        let bent: Vec<Point3<f64>> = real
            .iter()
            .map(|p| Point3::new(p.x, p.y + 10.0 * p.x * p.x, p.z))
            .collect();
        assert!(carry_registration(&real, &bent, &registered).is_none());
        assert!(carry_registration(&real, &virtual_[1..], &registered).is_none());
    }

    #[test]
    fn iqr_drops_the_far_outlier_only() {
        let keep = iqr_keep(&[1.0, 1.1, 0.9, 1.05, 0.95, 9.0], IQR_MULTIPLIER);
        assert_eq!(keep, [true, true, true, true, true, false]);
    }

    #[test]
    fn chordal_mean_of_symmetric_rotations_is_their_centre() {
        let axis = Vector3::z_axis();
        let base = Rotation3::from_euler_angles(0.2, 0.1, -0.3);
        let rs = [0.3, -0.3].map(|a| base * Rotation3::from_axis_angle(&axis, a));
        let m = chordal_mean(&rs);
        assert!((m.matrix() - base.matrix()).norm() < 1e-12);
        assert!((m.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn variances_and_covariance() {
        let v = [Vector3::new(1.0, 0.0, 2.0), Vector3::new(3.0, 0.0, -2.0)];
        assert_eq!(sample_variance(&v), Vector3::new(2.0, 0.0, 8.0));
        let c = covariance(&v);
        assert_eq!(c[(0, 2)], -4.0);
        assert_eq!(covariance(&v[..1]), Matrix3::zeros());
    }
}
