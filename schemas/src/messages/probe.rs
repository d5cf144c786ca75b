//! `ProbeInitialization` (`zeta_k`): skin contact candidates and 6-DoF probe poses from ATI.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::target::TaskType;
use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::geometry::{Mat3, Pose, Vec3};
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};
use crate::vocab::{LocationKey, OrganKey};

/// The acoustic access route of a candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AccessRoute {
    Anterior,
    Subcostal,
    Intercostal,
    /// Lateral or flank access (kidney, spleen).
    Lateral,
    Oblique,
    Posterior,
}

/// The imaging plane a pose is oriented for; it fixes where the probe marker points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ViewPlane {
    /// Marker toward the patient's head.
    Sagittal,
    /// Marker toward the patient's right.
    Transverse,
    /// Marker toward the head, plane through the flank.
    Coronal,
    /// Marker along the oblique (subcostal) line.
    Oblique,
    /// Marker along the intercostal space.
    Intercostal,
}

/// One skin contact candidate and its probe pose.
///
/// The probe frame: +z is the probe axis pointing into the patient (along `ray`), +x points
/// toward the probe's orientation marker, +y = z x x. `pose` is the TCP at the contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Candidate {
    /// 1 for the best candidate.
    pub rank: u32,
    /// Contact point `q` on the skin, `world`, metres.
    pub contact: Vec3,
    /// Outward unit normal `n(q)`.
    pub normal: Vec3,
    /// Unit ray `r(q)` from `q` toward the target.
    pub ray: Vec3,
    /// Probe TCP pose in `world`.
    pub pose: Pose,
    /// Probe TCP pose in `robot_base`, when the bed's extrinsics are known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_robot_base: Option<Pose>,
    /// Angle between the probe axis and `-n(q)`, radians.
    pub tilt_rad: f64,
    /// `s_align = -n(q)^T r(q)`, in `[-1, 1]`.
    pub s_align: f64,
    /// `s_skel = min(1, d_skel / delta_skel)`, in `[0, 1]`.
    pub s_skel: f64,
    /// `s = s_align * s_skel`.
    pub score: f64,
    pub access: AccessRoute,
    pub view: ViewPlane,
}

impl Validate for Candidate {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::point(&self.contact).map_err(|e| e.in_field("contact"))?;
        validate::unit(&self.normal).map_err(|e| e.in_field("normal"))?;
        validate::unit(&self.ray).map_err(|e| e.in_field("ray"))?;
        self.pose.validate().map_err(|e| e.in_field("pose"))?;
        self.pose_robot_base
            .validate()
            .map_err(|e| e.in_field("pose_robot_base"))?;
        validate::in_range(self.tilt_rad, 0.0, std::f64::consts::PI)
            .map_err(|e| e.in_field("tilt_rad"))?;
        validate::in_range(self.s_align, -1.0 - 1e-9, 1.0 + 1e-9)
            .map_err(|e| e.in_field("s_align"))?;
        validate::in_range(self.s_skel, 0.0, 1.0).map_err(|e| e.in_field("s_skel"))?;
        validate::in_range(self.score, -1.0 - 1e-9, 1.0 + 1e-9).map_err(|e| e.in_field("score"))?;
        if (self.score - self.s_align * self.s_skel).abs() > 1e-6 {
            return Err(ValidationError::at(
                "score",
                Violation::Other("score must equal s_align * s_skel".into()),
            ));
        }
        Ok(())
    }
}

/// The 95% uncertainty ellipse of the target projected onto the skin: the region a local
/// controller should sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SearchRegion {
    /// Ellipse centre on the skin, `world`, metres.
    pub center: Vec3,
    /// Outward skin normal at the centre.
    pub normal: Vec3,
    /// Unit tangent direction of the major axis.
    pub major_axis: Vec3,
    /// Semi-axes (major, minor), metres.
    pub semi_axes_m: [f64; 2],
    /// Probability mass inside the ellipse (0.95).
    pub confidence: f64,
    /// Patient-specific target covariance (`sigma2_pos` plus scale uncertainty carried to the
    /// target), `world` axes, m^2.
    pub covariance: Mat3,
    /// Population spread `Sigma_dc`, reported beside it, `world` axes, m^2.
    pub population_covariance: Mat3,
}

impl Validate for SearchRegion {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::point(&self.center).map_err(|e| e.in_field("center"))?;
        validate::unit(&self.normal).map_err(|e| e.in_field("normal"))?;
        validate::unit(&self.major_axis).map_err(|e| e.in_field("major_axis"))?;
        for (i, a) in self.semi_axes_m.iter().enumerate() {
            validate::in_range(*a, 0.0, 10.0).map_err(|e| e.in_index(i).in_field("semi_axes_m"))?;
        }
        validate::in_range(self.confidence, 0.0, 1.0).map_err(|e| e.in_field("confidence"))?;
        validate::covariance(&self.covariance).map_err(|e| e.in_field("covariance"))?;
        validate::covariance(&self.population_covariance)
            .map_err(|e| e.in_field("population_covariance"))
    }
}

/// Validity flags of one target.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct TargetFlags {
    /// The requested ROI is not a landmark of the organ; the centroid was used.
    pub fallback_to_centroid: bool,
    /// No skeleton was available: `s_skel = 1` for every candidate.
    pub no_skeleton: bool,
    /// No ray from the target meets the skin: there is no candidate.
    pub no_access: bool,
}

/// The initialization for one internal target point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TargetInit {
    /// The location actually targeted (`whole` after a fallback).
    pub location: LocationKey,
    /// The ROI as requested, when it differs from `location`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub requested: Option<String>,
    /// The target point `p_tar`, `world`, metres.
    pub p_tar: Vec3,
    /// The top-K candidates, best first.
    pub candidates: Vec<Candidate>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search_region: Option<SearchRegion>,
    pub flags: TargetFlags,
}

impl Validate for TargetInit {
    fn validate(&self) -> Result<(), ValidationError> {
        if let Some(r) = &self.requested {
            validate::text(r, 128).map_err(|e| e.in_field("requested"))?;
        }
        validate::point(&self.p_tar).map_err(|e| e.in_field("p_tar"))?;
        validate::each(&self.candidates, limits::MAX_CANDIDATES)
            .map_err(|e| e.in_field("candidates"))?;
        for (i, c) in self.candidates.iter().enumerate() {
            if c.rank as usize != i + 1 || (i > 0 && c.score > self.candidates[i - 1].score + 1e-12)
            {
                return Err(ValidationError::at(
                    "rank",
                    Violation::Other(
                        "candidates must be ranked 1, 2, ... by descending score".into(),
                    ),
                )
                .in_index(i)
                .in_field("candidates"));
            }
        }
        if self.flags.no_access != self.candidates.is_empty() {
            return Err(ValidationError::at(
                "flags",
                Violation::Other("no_access must be set exactly when there is no candidate".into()),
            ));
        }
        self.search_region
            .validate()
            .map_err(|e| e.in_field("search_region"))
    }
}

/// ATI output for one organ: per target, the ranked candidates and search region, in `world`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ProbeInitialization {
    pub schema_version: u32,
    pub envelope: Envelope,
    pub organ: OrganKey,
    pub task: TaskType,
    pub targets: Vec<TargetInit>,
    /// Distance from the flange to the probe tip along the probe axis, metres, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcp_offset_m: Option<f64>,
    /// True when computed from synthetic data.
    pub synthetic: bool,
}

impl Validate for ProbeInitialization {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        if self.targets.is_empty() {
            return Err(ValidationError::at("targets", Violation::Empty));
        }
        validate::each(&self.targets, limits::MAX_TARGETS).map_err(|e| e.in_field("targets"))?;
        for (i, t) in self.targets.iter().enumerate() {
            if !self.organ.has_location(&t.location) {
                return Err(ValidationError::at(
                    "location",
                    Violation::UnknownLocation {
                        organ: self.organ.as_str().into(),
                        location: t.location.as_str().into(),
                    },
                )
                .in_index(i)
                .in_field("targets"));
            }
        }
        if let Some(d) = self.tcp_offset_m {
            validate::in_range(d, 0.0, 2.0).map_err(|e| e.in_field("tcp_offset_m"))?;
        }
        Ok(())
    }
}
