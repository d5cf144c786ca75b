//! `AnatomyState` (`z_a`): the patient-specific organ and bone hypothesis from ARI.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::body::check_acs;
use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::geometry::{Frame, Mat3, Mesh, Transform, Vec3, expect_frame};
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};
use crate::vocab::{LocationKey, OrganKey};

/// A named anatomical landmark of an organ, in `world`, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Landmark {
    pub location: LocationKey,
    pub position: Vec3,
}

/// One instantiated organ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct OrganState {
    pub organ: OrganKey,
    /// The predicted world mesh `V_pred,world`, when requested.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<Mesh>,
    /// Centroid in `world`, metres.
    pub centroid: Vec3,
    /// Anisotropic log-scale `l = log s` relative to the template, per template axis.
    pub log_scale: Vec3,
    /// Mean orientation `R_k` (template frame to ACS), row-major rotation matrix.
    pub rotation: Mat3,
    /// Population covariance of the centroid displacement `Sigma_dc`, ACS axes, m^2.
    pub sigma_dc: Mat3,
    /// Residual variance of the position regressor per ACS axis, m^2.
    pub sigma2_pos: Vec3,
    /// Residual variance of the log-scale regressor per axis (log units squared).
    pub sigma2_scale: Vec3,
    /// Landmarks carried on template vertices, `whole` first.
    #[serde(default)]
    pub landmarks: Vec<Landmark>,
    /// The number of real subjects behind this organ's prior.
    pub prior_real_subjects: u32,
    /// True when the prior rests on a single real subject.
    pub single_subject_prior: bool,
}

fn check_rotation(r: &Mat3) -> Result<(), ValidationError> {
    for (i, row) in r.iter().enumerate() {
        validate::finite_all(row).map_err(|e| e.in_index(i))?;
    }
    let tol = 1e-3;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            if (dot - want).abs() > tol {
                return Err(ValidationError::new(Violation::Other(
                    "not an orthonormal matrix".into(),
                )));
            }
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if (det - 1.0).abs() > tol {
        return Err(ValidationError::new(Violation::Other(format!(
            "determinant {det}, not a rotation"
        ))));
    }
    Ok(())
}

fn non_negative(v: &Vec3) -> Result<(), ValidationError> {
    for (i, x) in v.iter().enumerate() {
        validate::in_range(*x, 0.0, 1e3).map_err(|e| e.in_index(i))?;
    }
    Ok(())
}

impl Validate for OrganState {
    fn validate(&self) -> Result<(), ValidationError> {
        if let Some(mesh) = &self.mesh {
            mesh.validate().map_err(|e| e.in_field("mesh"))?;
            expect_frame(mesh.frame, Frame::World)
                .map_err(|e| e.in_field("frame").in_field("mesh"))?;
        }
        validate::point(&self.centroid).map_err(|e| e.in_field("centroid"))?;
        for (i, x) in self.log_scale.iter().enumerate() {
            validate::in_range(*x, -5.0, 5.0).map_err(|e| e.in_index(i).in_field("log_scale"))?;
        }
        check_rotation(&self.rotation).map_err(|e| e.in_field("rotation"))?;
        validate::covariance(&self.sigma_dc).map_err(|e| e.in_field("sigma_dc"))?;
        non_negative(&self.sigma2_pos).map_err(|e| e.in_field("sigma2_pos"))?;
        non_negative(&self.sigma2_scale).map_err(|e| e.in_field("sigma2_scale"))?;
        validate::count(self.landmarks.len(), limits::MAX_LANDMARKS)
            .map_err(|e| e.in_field("landmarks"))?;
        for (i, l) in self.landmarks.iter().enumerate() {
            let at = |e: ValidationError| e.in_index(i).in_field("landmarks");
            if !self.organ.has_location(&l.location) {
                return Err(at(ValidationError::at(
                    "location",
                    Violation::UnknownLocation {
                        organ: self.organ.as_str().into(),
                        location: l.location.as_str().into(),
                    },
                )));
            }
            validate::point(&l.position).map_err(|e| at(e.in_field("position")))?;
        }
        if self.single_subject_prior != (self.prior_real_subjects == 1) {
            return Err(ValidationError::at(
                "single_subject_prior",
                Violation::Other(format!(
                    "must be true exactly when prior_real_subjects is 1 (it is {})",
                    self.prior_real_subjects
                )),
            ));
        }
        Ok(())
    }
}

/// Whether `key` is a bone key: `rib_cage`, `sternum`, `spine`, `pelvis`, `sacrum`,
/// `costal_cartilage`, or a finer key `rib_{left,right}_{1..12}`, `vertebra_{c1..c7,t1..t12,l1..l5}`,
/// `hip_{left,right}`, `femur_{left,right}`.
pub fn is_bone_key(key: &str) -> bool {
    const COARSE: [&str; 6] = [
        "rib_cage",
        "sternum",
        "spine",
        "pelvis",
        "sacrum",
        "costal_cartilage",
    ];
    if COARSE.contains(&key) {
        return true;
    }
    let numbered = |rest: &str, max: u32| rest.parse::<u32>().is_ok_and(|n| (1..=max).contains(&n));
    if let Some(rest) = key
        .strip_prefix("rib_left_")
        .or_else(|| key.strip_prefix("rib_right_"))
    {
        return numbered(rest, 12);
    }
    if let Some(rest) = key.strip_prefix("vertebra_") {
        return match rest.split_at_checked(1) {
            Some(("c", n)) => numbered(n, 7),
            Some(("t", n)) => numbered(n, 12),
            Some(("l", n)) => numbered(n, 5),
            _ => false,
        };
    }
    matches!(key, "hip_left" | "hip_right" | "femur_left" | "femur_right")
}

/// One instantiated bone (or bone group), with its mesh in `world`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BoneState {
    /// A bone key (see [`is_bone_key`]).
    pub bone: String,
    pub mesh: Mesh,
}

impl Validate for BoneState {
    fn validate(&self) -> Result<(), ValidationError> {
        if !is_bone_key(&self.bone) {
            return Err(ValidationError::at(
                "bone",
                Violation::Other(format!("`{}` is not a bone key", self.bone)),
            ));
        }
        self.mesh.validate().map_err(|e| e.in_field("mesh"))?;
        expect_frame(self.mesh.frame, Frame::World)
            .map_err(|e| e.in_field("frame").in_field("mesh"))
    }
}

/// The instantiated anatomy `z_a` of one patient, in `world`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct AnatomyState {
    pub schema_version: u32,
    pub envelope: Envelope,
    /// The ACS: `body` in `world`.
    pub acs: Transform,
    pub organs: Vec<OrganState>,
    #[serde(default)]
    pub bones: Vec<BoneState>,
    /// True when instantiated from synthetic data.
    pub synthetic: bool,
}

impl Validate for AnatomyState {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        check_acs(&self.acs).map_err(|e| e.in_field("acs"))?;
        validate::each(&self.organs, limits::MAX_ORGANS).map_err(|e| e.in_field("organs"))?;
        validate::each(&self.bones, limits::MAX_BONES).map_err(|e| e.in_field("bones"))
    }
}
