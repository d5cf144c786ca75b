//! `Outcome`: the observation `y` of the future posterior update, one per executed pose.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::envelope::Envelope;
use crate::error::{ValidationError, Violation};
use crate::geometry::{BlobRef, FramedPose};
use crate::ids::MessageId;
use crate::message::validate_header;
use crate::validate::{self, Validate};
use crate::vocab::{LocationKey, OrganKey};

/// Image quality of the acquired ultrasound view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ImageQuality {
    Good,
    Adequate,
    Poor,
    Unusable,
}

/// The verdict on the view obtained at a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct ViewVerdict {
    /// The target organ was seen.
    pub organ_seen: bool,
    /// The designated landmark was in the imaging plane, when judged.
    pub anatomy_match: Option<bool>,
    pub image_quality: ImageQuality,
}

/// Who gave the verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum VerdictSource {
    Operator,
    /// A scripted verdict (demo, simulation). Synthetic.
    Scripted,
    /// An automatic image classifier.
    Automatic,
}

/// What happened when the robot executed a pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Outcome {
    pub schema_version: u32,
    pub envelope: Envelope,
    /// The `ProbeInitialization` the pose came from.
    pub probe_init_message: MessageId,
    pub organ: OrganKey,
    pub location: LocationKey,
    /// Rank of the executed candidate (1 = best).
    pub candidate_rank: u32,
    /// The pose actually executed.
    pub executed_pose: FramedPose,
    /// Contact force along the probe axis, newtons, if measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_force_n: Option<f64>,
    pub verdict: ViewVerdict,
    pub verdict_source: VerdictSource,
    /// The ultrasound frame that was judged, if stored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ultrasound_frame: Option<BlobRef>,
}

impl Validate for Outcome {
    fn validate(&self) -> Result<(), ValidationError> {
        validate_header(self.schema_version, &self.envelope)?;
        if !self.organ.has_location(&self.location) {
            return Err(ValidationError::at(
                "location",
                Violation::UnknownLocation {
                    organ: self.organ.as_str().into(),
                    location: self.location.as_str().into(),
                },
            ));
        }
        if self.candidate_rank == 0 {
            return Err(ValidationError::at(
                "candidate_rank",
                Violation::OutOfRange {
                    value: 0.0,
                    min: 1.0,
                    max: 64.0,
                },
            ));
        }
        self.executed_pose
            .validate()
            .map_err(|e| e.in_field("executed_pose"))?;
        if let Some(f) = self.contact_force_n {
            validate::in_range(f, 0.0, 200.0).map_err(|e| e.in_field("contact_force_n"))?;
        }
        self.ultrasound_frame
            .validate()
            .map_err(|e| e.in_field("ultrasound_frame"))
    }
}
