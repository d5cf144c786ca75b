//! What ATI reads: the organs of an [`AnatomyState`] (as [`OrganView`]s), the skin and bone
//! indexes, the ACS and, optionally, the bed's robot extrinsic; and what it is asked
//! ([`AtiRequest`]).

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Vector3};
use same_schemas::{
    AnatomyState, Frame, LocationKey, Mat3, Mesh, OrganKey, OrganState, TargetSpec, TaskType,
    Transform, Validate, ValidationError, Violation,
};

use super::error::AtiError;
use super::skeleton::SkeletonIndex;
use super::skin::SkinIndex;
use crate::body::Acs;
use crate::convert::{pose_from_wire, quaternion_from_wire, vec_from_wire};

fn mat_from_wire(m: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[i][j])
}

/// One instantiated organ as ATI reads it: `world` positions, ACS-axis uncertainties.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganView {
    organ: OrganKey,
    centroid: Point3<f64>,
    landmarks: BTreeMap<LocationKey, Point3<f64>>,
    rotation: Rotation3<f64>,
    sigma2_pos: Vector3<f64>,
    sigma2_scale: Vector3<f64>,
    sigma_dc: Matrix3<f64>,
}

impl OrganView {
    /// The view of an ARI `OrganState`, checked by its schema rules (finite values, unit
    /// rotation, non-negative variances, PSD `Sigma_dc`, landmarks of this organ).
    pub fn from_state(state: &OrganState) -> Result<Self, AtiError> {
        state.validate().map_err(|error| AtiError::OrganSchema {
            organ: state.organ,
            error,
        })?;
        Ok(OrganView {
            organ: state.organ,
            centroid: Point3::from(vec_from_wire(&state.centroid)),
            landmarks: state
                .landmarks
                .iter()
                .map(|l| (l.location.clone(), Point3::from(vec_from_wire(&l.position))))
                .collect(),
            rotation: Rotation3::from_matrix(&mat_from_wire(&state.rotation)),
            sigma2_pos: vec_from_wire(&state.sigma2_pos),
            sigma2_scale: vec_from_wire(&state.sigma2_scale),
            sigma_dc: mat_from_wire(&state.sigma_dc),
        })
    }

    /// The organ.
    pub fn organ(&self) -> OrganKey {
        self.organ
    }

    /// The centroid, `world`, metres.
    pub fn centroid(&self) -> &Point3<f64> {
        &self.centroid
    }

    /// The landmark at `location`, `world`, metres, when ARI carried it.
    pub fn landmark(&self, location: &LocationKey) -> Option<&Point3<f64>> {
        self.landmarks.get(location)
    }

    /// The mean orientation `R_k`, template axes to ACS axes.
    pub fn rotation(&self) -> &Rotation3<f64> {
        &self.rotation
    }

    /// `sigma2_pos`, ACS axes, m^2.
    pub fn sigma2_pos(&self) -> &Vector3<f64> {
        &self.sigma2_pos
    }

    /// `sigma2_scale`, template axes, (log units)^2.
    pub fn sigma2_scale(&self) -> &Vector3<f64> {
        &self.sigma2_scale
    }

    /// `Sigma_dc`, ACS axes, m^2.
    pub fn sigma_dc(&self) -> &Matrix3<f64> {
        &self.sigma_dc
    }
}

/// The bed's `camera -> robot_base` extrinsic: the pose of `camera` in `robot_base`.
///
/// It maps ATI's `world` poses to `robot_base` only when `world` is `camera` (a camera
/// observation); [`AtiInput::with_robot_base`] is the caller's statement that it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraToRobotBase(Isometry3<f64>);

impl CameraToRobotBase {
    /// From the schema transform with `parent = robot_base`, `child = camera`.
    pub fn from_transform(t: &Transform) -> Result<Self, AtiError> {
        t.validate().map_err(AtiError::Extrinsic)?;
        check_frames(t, Frame::RobotBase, Frame::Camera).map_err(AtiError::Extrinsic)?;
        Ok(CameraToRobotBase(pose_from_wire(&same_schemas::Pose {
            position: t.translation,
            orientation: t.rotation,
        })))
    }

    /// `p_robot_base = T * p_camera`.
    pub fn isometry(&self) -> &Isometry3<f64> {
        &self.0
    }
}

fn check_frames(t: &Transform, parent: Frame, child: Frame) -> Result<(), ValidationError> {
    for (field, found, expected) in [("parent", t.parent, parent), ("child", t.child, child)] {
        if found != expected {
            return Err(ValidationError::at(
                field,
                Violation::WrongFrame {
                    found: found.as_str().into(),
                    expected: expected.as_str().into(),
                },
            ));
        }
    }
    Ok(())
}

/// The ACS of a schema transform `body` in `world`.
pub fn acs_from_transform(t: &Transform) -> Result<Acs, AtiError> {
    t.validate().map_err(AtiError::Acs)?;
    check_frames(t, Frame::World, Frame::Body).map_err(AtiError::Acs)?;
    Ok(Acs {
        origin: Point3::from(vec_from_wire(&t.translation)),
        axes: quaternion_from_wire(&t.rotation).to_rotation_matrix(),
    })
}

/// Everything ATI reads about one observation: built once, shared by every target.
#[derive(Debug, Clone)]
pub struct AtiInput {
    acs: Acs,
    skin: SkinIndex,
    skeleton: Option<SkeletonIndex>,
    organs: Vec<OrganView>,
    robot_base: Option<CameraToRobotBase>,
    synthetic: bool,
}

impl AtiInput {
    /// An input from its parts. `acs` is `body` in `world`.
    pub fn new(
        acs: Acs,
        skin: SkinIndex,
        skeleton: Option<SkeletonIndex>,
        organs: Vec<OrganView>,
        synthetic: bool,
    ) -> Self {
        AtiInput {
            acs,
            skin,
            skeleton,
            organs,
            robot_base: None,
            synthetic,
        }
    }

    /// The input of an ARI anatomy state and the observation's skin (`world`): builds the
    /// skin and skeleton BVHs and checks every organ.
    pub fn from_anatomy(anatomy: &AnatomyState, skin: &Mesh) -> Result<Self, AtiError> {
        let acs = acs_from_transform(&anatomy.acs)?;
        let skin = SkinIndex::new(skin)?;
        let skeleton = SkeletonIndex::new(&anatomy.bones)?;
        let organs = anatomy
            .organs
            .iter()
            .map(OrganView::from_state)
            .collect::<Result<_, _>>()?;
        Ok(AtiInput::new(
            acs,
            skin,
            skeleton,
            organs,
            anatomy.synthetic,
        ))
    }

    /// Adds the robot extrinsic, stating that `world` is `camera`: every candidate then also
    /// carries its pose in `robot_base`.
    pub fn with_robot_base(mut self, extrinsic: CameraToRobotBase) -> Self {
        self.robot_base = Some(extrinsic);
        self
    }

    /// The ACS (`body` in `world`).
    pub fn acs(&self) -> &Acs {
        &self.acs
    }

    /// The skin index.
    pub fn skin(&self) -> &SkinIndex {
        &self.skin
    }

    /// The skeleton index, when bones were predicted.
    pub fn skeleton(&self) -> Option<&SkeletonIndex> {
        self.skeleton.as_ref()
    }

    /// The organ view of `organ`.
    pub fn organ(&self, organ: OrganKey) -> Option<&OrganView> {
        self.organs.iter().find(|o| o.organ == organ)
    }

    /// The robot extrinsic, when given.
    pub fn robot_base(&self) -> Option<&CameraToRobotBase> {
        self.robot_base.as_ref()
    }

    /// Whether the input was computed from synthetic data.
    pub fn synthetic(&self) -> bool {
        self.synthetic
    }
}

/// What ATI is asked: the organ `o`, the task `tau` and the ROIs `r` (bare location keys,
/// `whole` or its alias `centroid`), one target per ROI, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct AtiRequest {
    pub organ: OrganKey,
    pub task: TaskType,
    pub rois: Vec<String>,
}

impl AtiRequest {
    /// The request of a grounded target: its ranked locations, best first.
    pub fn from_spec(spec: &TargetSpec) -> Self {
        AtiRequest {
            organ: spec.organ,
            task: spec.task,
            rois: spec
                .locations
                .iter()
                .map(|l| l.location.as_str().to_owned())
                .collect(),
        }
    }
}
