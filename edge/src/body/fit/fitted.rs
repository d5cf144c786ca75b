//! The fitted body and the `BodyState` parts it produces.

use nalgebra::{Point3, Vector3};
use same_schemas::{
    BodyState, Envelope, FitQuality, Frame, MacroParameters, Mesh, MessageId, Rig, SCHEMA_VERSION,
    Transform,
};

use super::FitError;
use crate::body::{Acs, BodyModel, Pose, PosedBody, ShapedBody, acs};
use crate::mesh_io::vertex_normals;

/// The body model fitted to an observation: shape, pose and how well it fits.
#[derive(Debug, Clone)]
pub struct FittedBody<'m> {
    macros: MacroParameters,
    inflation_m: f64,
    shaped: ShapedBody<'m>,
    pose: Pose,
    quality: FitQuality,
    /// The rest rig's ACS, in the model frame.
    rest_acs: Acs,
}

impl<'m> FittedBody<'m> {
    pub(super) fn new(
        model: &'m BodyModel,
        macros: MacroParameters,
        inflation_m: f64,
        pose: Pose,
        quality: FitQuality,
    ) -> Result<Self, FitError> {
        let shaped = super::objective::inflate(model.shape(&macros)?, inflation_m)?;
        let head = |name: &str| {
            model
                .joint_index(name)
                .map(|j| shaped.rest_joints()[j].head)
                .ok_or_else(|| crate::body::BodyError::Acs(format!("no joint `{name}`")))
        };
        let rest_acs = Acs::from_joints(
            &head(acs::HIP_LEFT)?,
            &head(acs::HIP_RIGHT)?,
            &head(acs::SHOULDER_LEFT)?,
            &head(acs::SHOULDER_RIGHT)?,
        )?;
        Ok(FittedBody {
            macros,
            inflation_m,
            shaped,
            pose,
            quality,
            rest_acs,
        })
    }

    /// The fitted macro parameters.
    pub fn macros(&self) -> MacroParameters {
        self.macros
    }

    /// The fitted soft-tissue offset along the rest normals, metres (0 without skin terms).
    pub fn inflation_m(&self) -> f64 {
        self.inflation_m
    }

    /// The fitted pose: placement model → `world` and local joint rotations.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// Residual distances, iterations and convergence.
    pub fn quality(&self) -> FitQuality {
        self.quality
    }

    /// The shaped body at rest, model frame.
    pub fn shaped(&self) -> &ShapedBody<'m> {
        &self.shaped
    }

    /// The posed body in `world`.
    pub fn posed(&self) -> Result<PosedBody<'_>, FitError> {
        Ok(self.shaped.pose(&self.pose)?)
    }

    /// Posed joint heads in `world`, metres, in the model's joint order.
    pub fn joint_heads(&self) -> Result<Vec<Point3<f64>>, FitError> {
        Ok(self
            .shaped
            .forward_kinematics(&self.pose)?
            .iter()
            .map(|g| Point3::from(*g.translation()))
            .collect())
    }

    /// The rest rig `G_rest` in `body` (the rest rig's own ACS coordinates).
    pub fn rest_rig(&self) -> Rig {
        self.shaped
            .rest_rig(Frame::Body, &self.rest_acs.local_transform())
    }

    /// The posed rig in `world`.
    pub fn posed_rig(&self) -> Result<Rig, FitError> {
        Ok(self.posed()?.rig())
    }

    /// The posed skin in `world`, with outward unit normals.
    pub fn skin(&self) -> Result<Mesh, FitError> {
        Ok(self.skin_mesh(&self.posed()?))
    }

    fn skin_mesh(&self, posed: &PosedBody<'_>) -> Mesh {
        let triangles = self.shaped.model().skin_triangles();
        let normals = vertex_normals(posed.skin(), triangles);
        let f32x3 = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        Mesh {
            frame: Frame::World,
            vertices: posed.skin().iter().map(|p| f32x3(&p.coords)).collect(),
            triangles: triangles.to_vec(),
            normals: Some(normals.iter().map(f32x3).collect()),
        }
    }

    /// The ACS of the posed rig: `body` in `world`.
    pub fn acs(&self) -> Result<Transform, FitError> {
        Ok(Acs::from_rig(&self.posed_rig()?)?.to_transform())
    }

    /// The fit as a `BodyState` message with `envelope`, fitted to the observation message
    /// `observation` (if any), labelled `synthetic` as its input was; the body is posed once.
    pub fn body_state(
        &self,
        envelope: Envelope,
        observation: Option<MessageId>,
        synthetic: bool,
    ) -> Result<BodyState, FitError> {
        let posed = self.posed()?;
        let posed_rig = posed.rig();
        Ok(BodyState {
            schema_version: SCHEMA_VERSION,
            envelope,
            observation_message: observation,
            macros: self.macros(),
            rest_rig: self.rest_rig(),
            acs: Acs::from_rig(&posed_rig)?.to_transform(),
            posed_rig,
            skin: self.skin_mesh(&posed),
            fit: self.quality(),
            synthetic,
        })
    }
}
