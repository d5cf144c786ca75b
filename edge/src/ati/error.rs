//! Why ATI could not initialize a target.

use same_schemas::{OrganKey, ValidationError};

/// A typed ATI failure naming the input and the reason. ATI never panics on bad input.
///
/// A target that no ray can reach is *not* an error: it is reported with
/// `TargetFlags::no_access` and no candidates.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AtiError {
    /// The skin mesh breaks a rule of the `Mesh` schema (frame, finite vertices, indices,
    /// unit normals).
    #[error("skin mesh: {0}")]
    SkinSchema(ValidationError),
    /// The skin has no triangle.
    #[error("skin mesh has no triangle")]
    EmptySkin,
    /// A skin triangle has (numerically) zero area, so it has no normal.
    #[error("skin triangle {triangle} is degenerate (area {area_m2:e} m^2)")]
    DegenerateSkinTriangle { triangle: usize, area_m2: f64 },
    /// The skin is not closed: `boundary_edges` edges belong to one triangle only.
    #[error("skin mesh is open: {boundary_edges} boundary edges")]
    OpenSkin { boundary_edges: usize },
    /// An edge is shared by more than two triangles or traversed twice in the same
    /// direction (non-manifold or inconsistently wound).
    #[error("skin mesh is non-manifold or inconsistently wound: {edges} bad edges")]
    NonManifoldSkin { edges: usize },
    /// The skin winds clockwise seen from outside (its normals point inward).
    #[error("skin mesh is inverted: signed volume {volume_m3:e} m^3")]
    InvertedSkin { volume_m3: f64 },
    /// A bone mesh breaks a rule of the `Mesh` schema.
    #[error("bone `{bone}` mesh: {error}")]
    BoneSchema {
        bone: String,
        error: ValidationError,
    },
    /// The ACS transform is not `body` in `world`, or not a valid rigid transform.
    #[error("acs: {0}")]
    Acs(ValidationError),
    /// The robot extrinsic is not `camera` in `robot_base`, or not a valid rigid transform.
    #[error("robot extrinsic: {0}")]
    Extrinsic(ValidationError),
    /// An organ of the anatomy state breaks a rule of its schema (a NaN, a rotation that is
    /// not orthonormal, a negative variance, a covariance that is not PSD, ...).
    #[error("organ `{organ}`: {error}")]
    OrganSchema {
        organ: OrganKey,
        error: ValidationError,
    },
    /// The requested organ is not in the anatomy state.
    #[error("organ `{0}` is not in the anatomy state")]
    MissingOrgan(OrganKey),
    /// No ROI was requested, or more than a message may carry.
    #[error("{count} ROIs requested; between 1 and {max} are allowed")]
    RoiCount { count: usize, max: usize },
    /// An ROI text is too long to be echoed in `TargetInit::requested`.
    #[error("ROI `{roi}...` is longer than {max} bytes")]
    RoiTooLong { roi: String, max: usize },
    /// The target point is not inside the skin.
    #[error("target `{location}` of `{organ}` at {p_tar_m:?} m lies outside the skin")]
    TargetOutsideBody {
        organ: OrganKey,
        location: String,
        p_tar_m: [f64; 3],
    },
    /// An [`AtiConfig`](super::AtiConfig) value is out of range.
    #[error("ATI configuration `{field}` = {value}: {reason}")]
    Config {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}
