//! `BodyState`: the body model fitted to an observation.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::geometry::{Frame, Mesh, Quaternion, Transform, Vec3, expect_frame};
use crate::ids::MessageId;
use crate::limits;
use crate::message::validate_header;
use crate::validate::{self, Validate};

/// MakeHuman macro parameters, each in `[0, 1]` as MakeHuman defines them
/// (gender 0 = female, 1 = male; age 0.5 = 25 years; height, weight, muscle, proportions
/// 0.5 = average).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MacroParameters {
    pub gender: f64,
    pub age: f64,
    pub muscle: f64,
    pub weight: f64,
    pub height: f64,
    pub proportions: f64,
}

impl Validate for MacroParameters {
    fn validate(&self) -> Result<(), ValidationError> {
        let fields = [
            ("gender", self.gender),
            ("age", self.age),
            ("muscle", self.muscle),
            ("weight", self.weight),
            ("height", self.height),
            ("proportions", self.proportions),
        ];
        for (name, v) in fields {
            validate::in_range(v, 0.0, 1.0).map_err(|e| e.in_field(name))?;
        }
        Ok(())
    }
}

/// One joint (bone) of a rig: head and tail positions in metres, and the joint's
/// orientation, in the rig's frame. Joints are listed parents first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigJoint {
    /// Bone name of the MakeHuman default rig, for example `spine03` or `upperleg01.L`.
    pub name: String,
    /// Index of the parent joint in the same list; `None` for the root.
    pub parent: Option<u32>,
    pub head: Vec3,
    pub tail: Vec3,
    pub orientation: Quaternion,
}

/// A skeleton in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Rig {
    pub frame: Frame,
    pub joints: Vec<RigJoint>,
}

impl Validate for Rig {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.joints.is_empty() {
            return Err(ValidationError::at("joints", Violation::Empty));
        }
        validate::count(self.joints.len(), limits::MAX_JOINTS).map_err(|e| e.in_field("joints"))?;
        for (i, j) in self.joints.iter().enumerate() {
            let at = |e: ValidationError| e.in_index(i).in_field("joints");
            validate::non_empty_text(&j.name, 64).map_err(|e| at(e.in_field("name")))?;
            if let Some(p) = j.parent
                && p as usize >= i
            {
                return Err(at(ValidationError::at(
                    "parent",
                    Violation::Other(format!("parent {p} must come before joint {i}")),
                )));
            }
            validate::point(&j.head).map_err(|e| at(e.in_field("head")))?;
            validate::point(&j.tail).map_err(|e| at(e.in_field("tail")))?;
            j.orientation
                .validate()
                .map_err(|e| at(e.in_field("orientation")))?;
        }
        Ok(())
    }
}

/// How well the fit matched its data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FitQuality {
    /// RMS distance of the fitted keypoints to the observed ones, metres.
    pub keypoint_rmse_m: Option<f64>,
    /// RMS of the bidirectional skin distance, metres.
    pub skin_rmse_m: Option<f64>,
    pub iterations: u32,
    pub converged: bool,
}

impl Validate for FitQuality {
    fn validate(&self) -> Result<(), ValidationError> {
        for (name, v) in [
            ("keypoint_rmse_m", self.keypoint_rmse_m),
            ("skin_rmse_m", self.skin_rmse_m),
        ] {
            if let Some(v) = v {
                validate::in_range(v, 0.0, 10.0).map_err(|e| e.in_field(name))?;
            }
        }
        Ok(())
    }
}

/// The fitted body: macro parameters, rest and posed rig, posed skin and the ACS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BodyState {
    pub schema_version: u32,
    pub envelope: Envelope,
    /// The `BodyObservation` it was fitted to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observation_message: Option<MessageId>,
    pub macros: MacroParameters,
    /// The rest rig `G_rest`, in `body`.
    pub rest_rig: Rig,
    /// The posed rig, in `world`.
    pub posed_rig: Rig,
    /// The posed skin, in `world`, with outward unit normals.
    pub skin: Mesh,
    /// The ACS: `body` in `world`.
    pub acs: Transform,
    pub fit: FitQuality,
    /// True when fitted to synthetic data.
    pub synthetic: bool,
}

impl Validate for BodyState {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        self.macros.validate().map_err(|e| e.in_field("macros"))?;
        self.rest_rig
            .validate()
            .map_err(|e| e.in_field("rest_rig"))?;
        expect_frame(self.rest_rig.frame, Frame::Body)
            .map_err(|e| e.in_field("frame").in_field("rest_rig"))?;
        self.posed_rig
            .validate()
            .map_err(|e| e.in_field("posed_rig"))?;
        expect_frame(self.posed_rig.frame, Frame::World)
            .map_err(|e| e.in_field("frame").in_field("posed_rig"))?;
        self.skin.validate().map_err(|e| e.in_field("skin"))?;
        expect_frame(self.skin.frame, Frame::World)
            .map_err(|e| e.in_field("frame").in_field("skin"))?;
        check_acs(&self.acs).map_err(|e| e.in_field("acs"))?;
        self.fit.validate().map_err(|e| e.in_field("fit"))
    }
}

/// Checks that a transform is an ACS: `body` in `world`.
pub(crate) fn check_acs(t: &Transform) -> Result<(), ValidationError> {
    t.validate()?;
    expect_frame(t.parent, Frame::World).map_err(|e| e.in_field("parent"))?;
    expect_frame(t.child, Frame::Body).map_err(|e| e.in_field("child"))
}
