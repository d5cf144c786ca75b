//! Online instantiation (paper, Methods "Actionable Target Initialization", equations
//! `V_pred,local` and `V_pred,world`): from a subject's rest-rig skeleton to organ hypotheses.
//!
//! Per organ, with `x = φ(J_local)`, `Δĉ = f_pos(x)`, `ℓ̂ = f_scale(x)`, `ŝ = exp ℓ̂`, the
//! template centroid `c̄` and the mean rotation `R̄`: a template point `v` maps to
//! `v_local = R̄ ((v − c̄) ⊙ ŝ) + c̄ + Δĉ` (the paper's row form
//! `((V − c̄) ⊙ ŝ) R̄ᵀ + c̄ + Δĉ`) and `v_world = o + A v_local` (`V_local R_ACS + o`). For an
//! organ, `v` runs over the mean local shape: the template (from the committed template
//! library, placed in the reference ACS, or the parametric ellipsoid) displaced by the mean
//! of the registered instances' canonical shapes ([`ShapeField`]). The centroid is
//! `c̄ + Δĉ`; the landmarks are the points `c̄ + f (v_i − c̄)` of their carried template
//! vertices `i`, and they and the optional mesh are mapped the same way. Preparation (parsing,
//! the template library, validation, matrix conversion) happens once in [`Prior`]; a call
//! allocates only its output.

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};
use same_schemas::vocab::{LocationKey, OrganKey};
use same_schemas::{BoneState, Frame, Landmark, Mesh, OrganState, Rig, Transform, is_bone_key};

use super::error::AriError;
use super::features::JointSubset;
use super::prior::{PriorAsset, StructureFit};
use super::regress::LinearModel;
use super::skeleton::Skeleton;
use super::template::library::TemplateLibrary;
use crate::ati::baseline::KeypointModel;
use crate::body::Acs;
use same_schemas::digest::sha256_hex;

/// The committed prior asset (format version 3: organs on the committed templates and the
/// skeleton prior), its file name and its manifest.
pub const PRIOR: &[u8] = include_bytes!("../../assets/ari_prior_v3.json");
pub const PRIOR_FILE: &str = "ari_prior_v3.json";
pub const PRIOR_MANIFEST: &str = include_str!("../../assets/ari_prior_v3.manifest.json");

/// The prepared regression and template of one structure (an organ or a bone group).
struct StructureModel {
    joints: JointSubset,
    position: LinearModel,
    scale: LinearModel,
    centroid: Point3<f64>,
    rotation: Rotation3<f64>,
    rotation_rows: [[f64; 3]; 3],
    sigma_dc: [[f64; 3]; 3],
    sigma2_pos: [f64; 3],
    sigma2_scale: [f64; 3],
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    real_subjects: u32,
}

/// The per-subject prediction of a structure: `Δĉ`, `ŝ` and the ACS.
struct Placement<'a> {
    model: &'a StructureModel,
    delta_c: Vector3<f64>,
    log_scale: Vector3<f64>,
    scale: Vector3<f64>,
    acs: &'a Acs,
}

impl Placement<'_> {
    /// `v_world = o + A (R̄ ((v − c̄) ⊙ ŝ) + c̄ + Δĉ)`.
    fn world(&self, v: &Point3<f64>) -> Point3<f64> {
        let m = self.model;
        let local =
            m.centroid + m.rotation * (v - m.centroid).component_mul(&self.scale) + self.delta_c;
        self.acs.to_parent(&local)
    }

    fn centroid(&self) -> Point3<f64> {
        self.acs.to_parent(&(self.model.centroid + self.delta_c))
    }

    fn mesh(&self) -> Mesh {
        Mesh {
            frame: Frame::World,
            vertices: self
                .model
                .vertices
                .iter()
                .map(|v| {
                    let p = self.world(v);
                    [p.x as f32, p.y as f32, p.z as f32]
                })
                .collect(),
            triangles: self.model.triangles.clone(),
            normals: None,
        }
    }
}

impl StructureModel {
    /// The prepared model of a fit whose mesh (`V_temp^local`, or the mean local shape) is
    /// `vertices` and `triangles`.
    fn from_fit(
        name: &str,
        fit: &StructureFit,
        vertices: Vec<Point3<f64>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Self, AriError> {
        let n = vertices.len();
        if n == 0 || triangles.iter().flatten().any(|&i| i as usize >= n) {
            return Err(AriError::Asset(format!("{name}: invalid template")));
        }
        if fit.real_subjects == 0 {
            return Err(AriError::Asset(format!("{name}: no real subject")));
        }
        let finite = fit
            .position
            .weights
            .iter()
            .chain(&fit.scale.weights)
            .flatten()
            .chain(&fit.position.bias)
            .chain(&fit.scale.bias)
            .copied()
            .chain(vertices.iter().flat_map(|p| p.iter().copied()))
            .all(|x: f64| x.is_finite());
        if !finite {
            return Err(AriError::Asset(format!("{name}: non-finite coefficients")));
        }
        Ok(StructureModel {
            joints: fit.joints,
            position: (&fit.position).into(),
            scale: (&fit.scale).into(),
            centroid: Point3::from(fit.template_centroid),
            rotation: check_rotation(name, &fit.mean_rotation)?,
            rotation_rows: fit.mean_rotation,
            sigma_dc: fit.sigma_dc,
            sigma2_pos: fit.sigma2_pos,
            sigma2_scale: fit.sigma2_scale,
            vertices,
            triangles,
            real_subjects: fit.real_subjects,
        })
    }

    /// `x = φ(J_local)`, `Δĉ = f_pos(x)`, `ℓ̂ = f_scale(x)`, `ŝ = exp ℓ̂`.
    fn place<'a>(&'a self, skeleton: &'a Skeleton) -> Placement<'a> {
        let x = self.joints.features(skeleton);
        let log_scale = self.scale.predict(&x);
        Placement {
            model: self,
            delta_c: self.position.predict(&x),
            log_scale,
            scale: log_scale.map(f64::exp),
            acs: skeleton.acs(),
        }
    }
}

struct OrganModel {
    organ: OrganKey,
    model: StructureModel,
    landmarks: Vec<(LocationKey, Point3<f64>)>,
}

struct BoneModel {
    bone: String,
    model: StructureModel,
}

impl std::fmt::Debug for OrganModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrganModel")
            .field("organ", &self.organ)
            .finish_non_exhaustive()
    }
}

impl std::fmt::Debug for BoneModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoneModel")
            .field("bone", &self.bone)
            .finish_non_exhaustive()
    }
}

/// A loaded, validated prior, ready for repeated instantiation.
#[derive(Debug)]
pub struct Prior {
    organs: Vec<OrganModel>,
    bones: Vec<BoneModel>,
    keypoint_baseline: Vec<KeypointModel>,
    sha256: String,
}

/// What to instantiate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Options {
    /// Also produce `V_pred,world` for each organ.
    pub meshes: bool,
}

/// Everything instantiated for one rig: the ACS, the organs and the bones, all in `world`.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// `body` in `world`.
    pub acs: Transform,
    pub organs: Vec<OrganState>,
    pub bones: Vec<BoneState>,
}

fn check_rotation(organ: &str, r: &[[f64; 3]; 3]) -> Result<Rotation3<f64>, AriError> {
    let m = Matrix3::from_fn(|i, j| r[i][j]);
    let err = (m * m.transpose() - Matrix3::identity()).norm();
    if !(err < 1e-6 && (m.determinant() - 1.0).abs() < 1e-6) {
        return Err(AriError::Asset(format!(
            "{organ}: mean rotation is not a rotation"
        )));
    }
    Ok(Rotation3::from_matrix_unchecked(m))
}

impl Prior {
    /// The committed prior ([`PRIOR`]) on the committed template library.
    pub fn committed() -> Result<Self, AriError> {
        Self::from_bytes(PRIOR)
    }

    /// Parses and validates an asset trained on the committed template library.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AriError> {
        Self::from_bytes_with(bytes, &TemplateLibrary::committed()?)
    }

    /// Parses and validates an asset trained on `library`.
    pub fn from_bytes_with(bytes: &[u8], library: &TemplateLibrary) -> Result<Self, AriError> {
        let asset = PriorAsset::from_bytes(bytes)?;
        Self::from_asset(&asset, sha256_hex(bytes), library)
    }

    fn from_asset(
        asset: &PriorAsset,
        sha256: String,
        library: &TemplateLibrary,
    ) -> Result<Self, AriError> {
        if asset.templates.sha256 != library.sha256() {
            return Err(AriError::Asset(format!(
                "the prior was trained on template library {} (sha256 {}), not on {}",
                asset.templates.file,
                asset.templates.sha256,
                library.sha256()
            )));
        }
        let mut organs: Vec<OrganModel> = Vec::with_capacity(asset.organs.len());
        for o in &asset.organs {
            let name = o.organ.as_str();
            if organs.iter().any(|m| m.organ == o.organ) {
                return Err(AriError::Asset(format!("{name} appears twice")));
            }
            let template = o.template.mesh(o.organ, library)?;
            let shape = o.mean_shape.apply(&template.vertices);
            let c = Point3::from(o.fit.template_centroid);
            let landmarks = o
                .landmarks
                .iter()
                .map(|l| {
                    let v = shape.get(l.vertex as usize).ok_or_else(|| {
                        AriError::Asset(format!("{name}: landmark vertex out of range"))
                    })?;
                    Ok((l.location.clone(), c + (v - c) * l.depth))
                })
                .collect::<Result<Vec<_>, AriError>>()?;
            organs.push(OrganModel {
                organ: o.organ,
                model: StructureModel::from_fit(name, &o.fit, shape, template.triangles)?,
                landmarks,
            });
        }
        let mut bones: Vec<BoneModel> = Vec::with_capacity(asset.bones.len());
        for b in &asset.bones {
            if !is_bone_key(&b.bone) || bones.iter().any(|m| m.bone == b.bone) {
                return Err(AriError::Asset(format!(
                    "`{}` is not a bone key or appears twice",
                    b.bone
                )));
            }
            bones.push(BoneModel {
                bone: b.bone.clone(),
                model: StructureModel::from_fit(
                    &b.bone,
                    &b.fit,
                    b.template_vertices
                        .iter()
                        .map(|p| Point3::from(*p))
                        .collect(),
                    b.template_triangles.clone(),
                )?,
            });
        }
        Ok(Prior {
            organs,
            bones,
            keypoint_baseline: asset.keypoint_baseline.clone(),
            sha256,
        })
    }

    /// Hex sha256 of the asset bytes (for the envelope's asset list).
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// The organs of the prior, in asset order.
    pub fn organs(&self) -> impl Iterator<Item = OrganKey> + '_ {
        self.organs.iter().map(|m| m.organ)
    }

    fn model(&self, organ: OrganKey) -> Result<&OrganModel, AriError> {
        self.organs
            .iter()
            .find(|m| m.organ == organ)
            .ok_or_else(|| AriError::UnknownOrgan(organ.as_str().to_owned()))
    }

    /// One organ for the skeleton (in `world`).
    pub fn instantiate_organ(
        &self,
        skeleton: &Skeleton,
        organ: OrganKey,
        options: Options,
    ) -> Result<OrganState, AriError> {
        Ok(self.model(organ)?.instantiate(skeleton, options))
    }

    /// One organ placed with descriptors given by the caller instead of the regressors'
    /// (`Δc`, ACS axes, metres; `ℓ`), with the prior's template, `R̄` and uncertainty: the
    /// common placement of the ARI evaluation's baselines.
    pub fn instantiate_organ_from(
        &self,
        skeleton: &Skeleton,
        organ: OrganKey,
        delta_c: Vector3<f64>,
        log_scale: Vector3<f64>,
        options: Options,
    ) -> Result<OrganState, AriError> {
        let m = self.model(organ)?;
        let placed = Placement {
            model: &m.model,
            delta_c,
            log_scale,
            scale: log_scale.map(f64::exp),
            acs: skeleton.acs(),
        };
        Ok(m.instantiate_placed(placed, options))
    }

    /// Every organ of the prior for the skeleton (in `world`).
    pub fn instantiate(&self, skeleton: &Skeleton, options: Options) -> Vec<OrganState> {
        self.organs
            .iter()
            .map(|m| m.instantiate(skeleton, options))
            .collect()
    }

    /// ATI's keypoint baseline of `organ`, when the asset calibrated one.
    pub fn keypoint_baseline(&self, organ: OrganKey) -> Option<&KeypointModel> {
        self.keypoint_baseline.iter().find(|m| m.organ == organ)
    }

    /// The bone groups of the skeleton prior, in asset order.
    pub fn bones(&self) -> impl Iterator<Item = &str> + '_ {
        self.bones.iter().map(|m| m.bone.as_str())
    }

    /// Every bone group of the skeleton prior for the skeleton, meshes in `world`.
    pub fn instantiate_bones(&self, skeleton: &Skeleton) -> Vec<BoneState> {
        self.bones
            .iter()
            .map(|b| BoneState {
                bone: b.bone.clone(),
                mesh: b.model.place(skeleton).mesh(),
            })
            .collect()
    }

    /// Every organ and bone group for a body-model rig in `world`, with the ACS.
    pub fn instantiate_rig(&self, rig: &Rig, options: Options) -> Result<Instance, AriError> {
        if rig.frame != Frame::World {
            return Err(AriError::DegenerateRig(format!(
                "the rig is in `{:?}`, not `world`",
                rig.frame
            )));
        }
        let skeleton = Skeleton::from_rig(rig)?;
        Ok(Instance {
            acs: skeleton.acs().to_transform(),
            organs: self.instantiate(&skeleton, options),
            bones: self.instantiate_bones(&skeleton),
        })
    }
}

impl OrganModel {
    fn instantiate(&self, skeleton: &Skeleton, options: Options) -> OrganState {
        self.instantiate_placed(self.model.place(skeleton), options)
    }

    fn instantiate_placed(&self, placed: Placement<'_>, options: Options) -> OrganState {
        let centroid = placed.centroid();
        let mut landmarks = Vec::with_capacity(self.landmarks.len() + 1);
        landmarks.push(Landmark {
            location: LocationKey::WHOLE,
            position: centroid.into(),
        });
        landmarks.extend(self.landmarks.iter().map(|(l, p)| Landmark {
            location: l.clone(),
            position: placed.world(p).into(),
        }));
        let m = &self.model;
        OrganState {
            organ: self.organ,
            mesh: options.meshes.then(|| placed.mesh()),
            centroid: centroid.into(),
            log_scale: <[f64; 3]>::from(placed.log_scale),
            rotation: m.rotation_rows,
            sigma_dc: m.sigma_dc,
            sigma2_pos: m.sigma2_pos,
            sigma2_scale: m.sigma2_scale,
            landmarks,
            prior_real_subjects: m.real_subjects,
            single_subject_prior: m.real_subjects == 1,
        }
    }
}
