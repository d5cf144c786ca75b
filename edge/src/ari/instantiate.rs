//! Online instantiation (paper, Methods "Actionable Target Initialization", equations
//! `V_pred,local` and `V_pred,world`): from a subject's rest-rig skeleton to organ hypotheses.
//!
//! Per organ, with `x = φ(J_local)`, `Δĉ = f_pos(x)`, `ℓ̂ = f_scale(x)`, `ŝ = exp ℓ̂`, the
//! template centroid `c̄` and the mean rotation `R̄`: a template point `v` maps to
//! `v_local = R̄ ((v − c̄) ⊙ ŝ) + c̄ + Δĉ` (the paper's row form
//! `((V − c̄) ⊙ ŝ) R̄ᵀ + c̄ + Δĉ`) and `v_world = o + A v_local` (`V_local R_ACS + o`). The
//! centroid is `c̄ + Δĉ`; landmarks and the optional mesh are template points mapped the same
//! way. Preparation (parsing, validation, matrix conversion) happens once in [`Prior`]; a
//! call allocates only its output.

use nalgebra::{Matrix3, Point3, Rotation3};
use same_schemas::vocab::{LocationKey, OrganKey};
use same_schemas::{Frame, Landmark, Mesh, OrganState, Rig, Transform};

use super::error::AriError;
use super::features::JointSubset;
use super::prior::{PriorAsset, sha256_hex};
use super::regress::LinearModel;
use super::skeleton::Skeleton;
use crate::body::Acs;

/// The committed prior asset and its manifest.
pub const PRIOR_V1: &[u8] = include_bytes!("../../assets/ari_prior_v1.json");
pub const PRIOR_V1_MANIFEST: &str = include_str!("../../assets/ari_prior_v1.manifest.json");

struct OrganModel {
    organ: OrganKey,
    joints: JointSubset,
    position: LinearModel,
    scale: LinearModel,
    centroid: Point3<f64>,
    rotation: Rotation3<f64>,
    rotation_rows: [[f64; 3]; 3],
    sigma_dc: [[f64; 3]; 3],
    sigma2_pos: [f64; 3],
    sigma2_scale: [f64; 3],
    landmarks: Vec<(LocationKey, Point3<f64>)>,
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    real_subjects: u32,
}

impl std::fmt::Debug for OrganModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrganModel")
            .field("organ", &self.organ)
            .finish_non_exhaustive()
    }
}

/// A loaded, validated prior, ready for repeated instantiation.
#[derive(Debug)]
pub struct Prior {
    organs: Vec<OrganModel>,
    sha256: String,
}

/// What to instantiate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Options {
    /// Also produce `V_pred,world` for each organ.
    pub meshes: bool,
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
    /// The committed prior ([`PRIOR_V1`]).
    pub fn v1() -> Result<Self, AriError> {
        Self::from_bytes(PRIOR_V1)
    }

    /// Parses and validates an asset.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AriError> {
        let asset = PriorAsset::from_bytes(bytes)?;
        Self::from_asset(&asset, sha256_hex(bytes))
    }

    fn from_asset(asset: &PriorAsset, sha256: String) -> Result<Self, AriError> {
        let mut organs: Vec<OrganModel> = Vec::with_capacity(asset.organs.len());
        for o in &asset.organs {
            let name = o.organ.as_str();
            if organs.iter().any(|m| m.organ == o.organ) {
                return Err(AriError::Asset(format!("{name} appears twice")));
            }
            let n = o.template_vertices.len();
            if n == 0
                || o.template_triangles
                    .iter()
                    .flatten()
                    .any(|&i| i as usize >= n)
            {
                return Err(AriError::Asset(format!("{name}: invalid template")));
            }
            if o.real_subjects == 0 {
                return Err(AriError::Asset(format!("{name}: no real subject")));
            }
            let finite = o
                .position
                .weights
                .iter()
                .chain(&o.scale.weights)
                .flatten()
                .chain(&o.position.bias)
                .chain(&o.scale.bias)
                .chain(o.template_vertices.iter().flatten())
                .all(|x| x.is_finite());
            if !finite {
                return Err(AriError::Asset(format!("{name}: non-finite coefficients")));
            }
            organs.push(OrganModel {
                organ: o.organ,
                joints: o.joints,
                position: (&o.position).into(),
                scale: (&o.scale).into(),
                centroid: Point3::from(o.template_centroid),
                rotation: check_rotation(name, &o.mean_rotation)?,
                rotation_rows: o.mean_rotation,
                sigma_dc: o.sigma_dc,
                sigma2_pos: o.sigma2_pos,
                sigma2_scale: o.sigma2_scale,
                landmarks: o
                    .landmarks
                    .iter()
                    .map(|l| (l.location.clone(), Point3::from(l.point)))
                    .collect(),
                vertices: o
                    .template_vertices
                    .iter()
                    .map(|p| Point3::from(*p))
                    .collect(),
                triangles: o.template_triangles.clone(),
                real_subjects: o.real_subjects,
            });
        }
        Ok(Prior { organs, sha256 })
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

    /// Every organ of the prior for the skeleton (in `world`).
    pub fn instantiate(&self, skeleton: &Skeleton, options: Options) -> Vec<OrganState> {
        self.organs
            .iter()
            .map(|m| m.instantiate(skeleton, options))
            .collect()
    }

    /// Every organ for a body-model rest rig in `world`; returns the ACS (`body` in `world`)
    /// with the organs.
    pub fn instantiate_rig(
        &self,
        rig: &Rig,
        options: Options,
    ) -> Result<(Transform, Vec<OrganState>), AriError> {
        if rig.frame != Frame::World {
            return Err(AriError::DegenerateRig(format!(
                "the rig is in `{:?}`, not `world`",
                rig.frame
            )));
        }
        let skeleton = Skeleton::from_rig(rig)?;
        Ok((
            skeleton.acs().to_transform(),
            self.instantiate(&skeleton, options),
        ))
    }
}

impl OrganModel {
    fn instantiate(&self, skeleton: &Skeleton, options: Options) -> OrganState {
        let x = self.joints.features(skeleton);
        let delta_c = self.position.predict(&x);
        let log_scale = self.scale.predict(&x);
        let s = log_scale.map(f64::exp);
        let acs: &Acs = skeleton.acs();
        let world = |v: &Point3<f64>| -> Point3<f64> {
            let local =
                self.centroid + self.rotation * (v - self.centroid).component_mul(&s) + delta_c;
            acs.to_parent(&local)
        };
        let centroid = acs.to_parent(&(self.centroid + delta_c));
        let mut landmarks = Vec::with_capacity(self.landmarks.len() + 1);
        landmarks.push(Landmark {
            location: LocationKey::WHOLE,
            position: centroid.into(),
        });
        landmarks.extend(self.landmarks.iter().map(|(l, p)| Landmark {
            location: l.clone(),
            position: world(p).into(),
        }));
        let mesh = options.meshes.then(|| Mesh {
            frame: Frame::World,
            vertices: self
                .vertices
                .iter()
                .map(|v| {
                    let p = world(v);
                    [p.x as f32, p.y as f32, p.z as f32]
                })
                .collect(),
            triangles: self.triangles.clone(),
            normals: None,
        });
        OrganState {
            organ: self.organ,
            mesh,
            centroid: centroid.into(),
            log_scale: <[f64; 3]>::from(log_scale),
            rotation: self.rotation_rows,
            sigma_dc: self.sigma_dc,
            sigma2_pos: self.sigma2_pos,
            sigma2_scale: self.sigma2_scale,
            landmarks,
            prior_real_subjects: self.real_subjects,
            single_subject_prior: self.real_subjects == 1,
        }
    }
}
