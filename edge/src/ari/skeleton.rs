//! The ARI joint whitelist and the skeletons built from it.
//!
//! The prior is conditioned on a small, fixed set of trunk joints read the same way offline
//! and online: from the rig of the body model fitted to the subject ([`Skeleton::from_rig`]),
//! a cohort subject's skin ([`cohort::rig`](super::cohort::rig)) or the observation at the
//! bedside. This shared definition is what keeps training and inference consistent. A CT's
//! bone labels give the same joints anatomically ([`import::keypoints`](super::import::keypoints)),
//! which the import keeps as notes only: MakeHuman's joints do not sit on the bones.
//!
//! The paper's whitelist also has spine joints. The rig has them (MakeHuman `spine01`-`04`),
//! and a whitelist with them was tried (2026-12-15, `same eval ari` with the default
//! protocol): the nearest three joints of most organs became three spine joints, whose
//! translation-free features `φ` see a short, nearly straight segment and no longer the
//! trunk's length, and the leave-one-out centroid error rose from 21.4 to 38.5 mm (the
//! lungs 19 → 65 mm, superior–inferior). The fitted spine also bends with the fit's free
//! `spine03` rotation, which moves every joint above it. So the whitelist stays the hips,
//! shoulders and neck.

use nalgebra::Point3;
use same_schemas::Rig;
use serde::{Deserialize, Serialize};

use super::error::AriError;
use crate::body::Acs;
use crate::body::acs::{HIP_LEFT, HIP_RIGHT, SHOULDER_LEFT, SHOULDER_RIGHT};

/// Rig bone whose head is the neck joint (the cervicothoracic junction).
pub const NECK: &str = "neck01";

/// Accepted distance between mid-hip and mid-shoulder, metres. Outside this range the rig is
/// not an adult trunk in metres (a millimetre rig, or a collapsed one).
pub const TRUNK_LENGTH_M: std::ops::RangeInclusive<f64> = 0.2..=1.2;

/// A whitelist joint. The order of [`Joint::ALL`] is the joint id stored in the prior.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joint {
    /// Centre of the left femoral head; rig: head of `upperleg01.L`.
    LeftHip,
    /// Centre of the right femoral head; rig: head of `upperleg01.R`.
    RightHip,
    /// Midpoint of the hips (the ACS origin).
    MidHip,
    /// Centre of the left humeral head; rig: head of `upperarm01.L`.
    LeftShoulder,
    /// Centre of the right humeral head; rig: head of `upperarm01.R`.
    RightShoulder,
    /// Superior end of the thoracic spine; rig: head of `neck01`.
    Neck,
}

impl Joint {
    /// The whitelist, in joint-id order.
    pub const ALL: [Joint; 6] = [
        Joint::LeftHip,
        Joint::RightHip,
        Joint::MidHip,
        Joint::LeftShoulder,
        Joint::RightShoulder,
        Joint::Neck,
    ];

    /// Index of the joint in [`Joint::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The snake_case name used in files (`left_hip`, ...), that of the keypoint vocabulary.
    pub fn as_str(self) -> &'static str {
        match self {
            Joint::LeftHip => "left_hip",
            Joint::RightHip => "right_hip",
            Joint::MidHip => "mid_hip",
            Joint::LeftShoulder => "left_shoulder",
            Joint::RightShoulder => "right_shoulder",
            Joint::Neck => "neck",
        }
    }

    /// The joint of a name written by [`Joint::as_str`].
    pub fn from_name(name: &str) -> Option<Joint> {
        Joint::ALL.into_iter().find(|j| j.as_str() == name)
    }
}

/// Whitelist joints of which some may be missing (a field of view that misses the shoulders).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PartialSkeleton {
    joints: [Option<Point3<f64>>; 6],
}

impl PartialSkeleton {
    /// Sets `joint`; `MidHip` is derived, so setting a hip also updates it.
    pub fn set(&mut self, joint: Joint, p: Point3<f64>) {
        self.joints[joint.index()] = Some(p);
        if let (Some(l), Some(r)) = (self.get(Joint::LeftHip), self.get(Joint::RightHip)) {
            self.joints[Joint::MidHip.index()] = Some(nalgebra::center(&l, &r));
        }
    }

    pub fn get(&self, joint: Joint) -> Option<Point3<f64>> {
        self.joints[joint.index()]
    }

    /// The joints that are missing, in id order.
    pub fn missing(&self) -> Vec<Joint> {
        Joint::ALL
            .into_iter()
            .filter(|j| self.get(*j).is_none())
            .collect()
    }

    /// The complete skeleton, or the first missing joint.
    pub fn complete(&self) -> Result<Skeleton, AriError> {
        let mut out = [Point3::origin(); 6];
        for j in Joint::ALL {
            out[j.index()] = self.get(j).ok_or(AriError::MissingJoint(j))?;
        }
        Skeleton::new(out)
    }
}

/// All whitelist joints, in one frame (metres), checked to span an anatomical frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Skeleton {
    joints: [Point3<f64>; 6],
    acs: Acs,
}

impl Skeleton {
    /// A skeleton from joints in [`Joint::ALL`] order. Fails on non-finite joints, a trunk
    /// length outside [`TRUNK_LENGTH_M`] or hips and shoulders without a lateral cue.
    pub fn new(joints: [Point3<f64>; 6]) -> Result<Self, AriError> {
        if let Some(j) = Joint::ALL
            .into_iter()
            .find(|j| !joints[j.index()].iter().all(|c| c.is_finite()))
        {
            return Err(AriError::DegenerateRig(format!(
                "joint `{}` is not finite",
                j.as_str()
            )));
        }
        let at = |j: Joint| joints[j.index()];
        let trunk = (nalgebra::center(&at(Joint::LeftShoulder), &at(Joint::RightShoulder))
            - nalgebra::center(&at(Joint::LeftHip), &at(Joint::RightHip)))
        .norm();
        if !TRUNK_LENGTH_M.contains(&trunk) {
            return Err(AriError::DegenerateRig(format!(
                "mid-hip to mid-shoulder is {trunk} m, outside {:?} m (wrong units?)",
                TRUNK_LENGTH_M
            )));
        }
        let acs = Acs::from_joints(
            &at(Joint::LeftHip),
            &at(Joint::RightHip),
            &at(Joint::LeftShoulder),
            &at(Joint::RightShoulder),
        )
        .map_err(|e| AriError::DegenerateRig(e.to_string()))?;
        Ok(Skeleton { joints, acs })
    }

    /// The whitelist joints of a body-model rig (the rest rig of a fitted body): hips and
    /// shoulders from the heads of the bones that also define the ACS, the neck from the head
    /// of [`NECK`], mid-hip derived.
    pub fn from_rig(rig: &Rig) -> Result<Self, AriError> {
        let head = |name: &str, joint: Joint| {
            rig.joints
                .iter()
                .find(|j| j.name == name)
                .map(|j| Point3::from(j.head))
                .ok_or(AriError::MissingJoint(joint))
        };
        let mut s = PartialSkeleton::default();
        s.set(Joint::LeftHip, head(HIP_LEFT, Joint::LeftHip)?);
        s.set(Joint::RightHip, head(HIP_RIGHT, Joint::RightHip)?);
        s.set(
            Joint::LeftShoulder,
            head(SHOULDER_LEFT, Joint::LeftShoulder)?,
        );
        s.set(
            Joint::RightShoulder,
            head(SHOULDER_RIGHT, Joint::RightShoulder)?,
        );
        s.set(Joint::Neck, head(NECK, Joint::Neck)?);
        s.complete()
    }

    /// The joint's position in the skeleton's frame, metres.
    pub fn joint(&self, joint: Joint) -> Point3<f64> {
        self.joints[joint.index()]
    }

    /// All joints in [`Joint::ALL`] order.
    pub fn joints(&self) -> &[Point3<f64>; 6] {
        &self.joints
    }

    /// The subject's ACS, built by [`Acs::from_joints`] from the hips and shoulders.
    pub fn acs(&self) -> &Acs {
        &self.acs
    }

    /// The joint in ACS coordinates (`body`), metres.
    pub fn local(&self, joint: Joint) -> Point3<f64> {
        self.acs.to_local(&self.joint(joint))
    }

    /// The skeleton with every joint mapped by `f` (for example into another frame).
    pub fn map(&self, f: impl Fn(&Point3<f64>) -> Point3<f64>) -> Result<Self, AriError> {
        Skeleton::new(self.joints.map(|p| f(&p)))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An upright adult skeleton in a body-aligned frame, metres.
    pub(crate) fn upright() -> Skeleton {
        let mut s = PartialSkeleton::default();
        s.set(Joint::LeftHip, Point3::new(0.09, 0.0, 0.0));
        s.set(Joint::RightHip, Point3::new(-0.09, 0.0, 0.0));
        s.set(Joint::LeftShoulder, Point3::new(0.18, 0.5, -0.02));
        s.set(Joint::RightShoulder, Point3::new(-0.18, 0.5, -0.02));
        s.set(Joint::Neck, Point3::new(0.0, 0.55, -0.04));
        s.complete().unwrap()
    }

    #[test]
    fn mid_hip_is_derived_and_names_round_trip() {
        let s = upright();
        assert_eq!(s.joint(Joint::MidHip), Point3::new(0.0, 0.0, 0.0));
        for j in Joint::ALL {
            assert_eq!(Joint::from_name(j.as_str()), Some(j));
        }
    }

    #[test]
    fn missing_and_millimetre_skeletons_are_rejected() {
        let mut s = PartialSkeleton::default();
        s.set(Joint::LeftHip, Point3::new(0.09, 0.0, 0.0));
        assert!(matches!(
            s.complete(),
            Err(AriError::MissingJoint(Joint::RightHip))
        ));
        let mm = upright().joints().map(|p| p * 1000.0);
        assert!(matches!(Skeleton::new(mm), Err(AriError::DegenerateRig(_))));
    }
}
