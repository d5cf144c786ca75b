//! The MakeHuman parametric body model (trunk and limbs): macro blending, rest rig, forward
//! kinematics, linear blend skinning and the anatomical coordinate system.
//!
//! # Frames and units
//! Metres. The *model frame* has MakeHuman's axes, which are the `body` axes (+x the
//! subject's left, +y superior, +z anterior), and MakeHuman's origin; the MakeHuman OBJ is in
//! decimetres and is converted on reading. The ACS ([`Acs`]) relates a rig's frame to `body`.
//!
//! # Blending rule
//! Vertices are `base + Σ_t c_t · offsets_t` over the 192 adult macro targets, with the
//! coefficients `c_t` of MakeHuman 1.1's rule (see [`macros`]); coefficients below 1e-9 are
//! skipped. Each joint's head and tail are means of fixed vertex sets (the rig's `CUBE`,
//! `VERTEX` and `MEAN` strategies) of the blended vertices, so they move with the shape.
//!
//! # Kinematics
//! Joint transforms follow the paper's row-vector convention ([`JointTransform`]): forward
//! kinematics composes `G_pose_j = P_j G_rest_j G_rest_parent⁻¹ G_pose_parent`, and skinning is
//! `[v' 1] = [v 1] Σ_j w_vj G_rest_j⁻¹ G_pose_j`.
//!
//! # Asset
//! At run time the model is read from the committed asset `edge/assets/body_model_v1.bin`
//! ([`BodyModel::load`]), built by [`asset::build`] from `../shared`; its format is documented
//! in [`asset`].

pub mod acs;
pub mod asset;
mod data;
pub mod error;
pub mod fit;
pub mod macros;
mod model;
mod skeleton;
pub mod source;
pub mod transform;

pub use acs::Acs;
pub use data::{BASE_UNIT_M, TARGET_UNIT_M};
pub use error::BodyError;
pub use model::{BodyModel, Pose, PosedBody, RestJoint, ShapedBody};
pub use transform::JointTransform;
