//! Geometric primitives shared by all messages.
//!
//! Units: metres. Frames are right-handed and named on every geometric value. Quaternions are
//! `(x, y, z, w)`, as in ROS and Foxglove. Matrices are row-major `[[f64; 3]; 3]`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{ValidationError, Violation};
use crate::limits;
use crate::validate::{self, Validate};

/// The coordinate frames of SAMe (see `docs/conventions.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// Camera optical frame: +x right, +y down, +z forward (out of the lens).
    Camera,
    /// The observation's frame: that of a skin mesh, or `camera` itself for a camera
    /// observation.
    World,
    /// The subject's anatomical coordinate system (ACS): +x to the subject's left,
    /// +y superior, +z anterior, origin at the ACS origin.
    Body,
    /// The robot's base frame, reached from `camera` through per-bed extrinsics.
    RobotBase,
}

impl Frame {
    /// The frame's name as written in messages and Foxglove transforms.
    pub fn as_str(self) -> &'static str {
        match self {
            Frame::Camera => "camera",
            Frame::World => "world",
            Frame::Body => "body",
            Frame::RobotBase => "robot_base",
        }
    }
}

/// Checks that `found` is `expected`.
pub fn expect_frame(found: Frame, expected: Frame) -> Result<(), ValidationError> {
    if found == expected {
        Ok(())
    } else {
        Err(ValidationError::new(Violation::WrongFrame {
            found: found.as_str().into(),
            expected: expected.as_str().into(),
        }))
    }
}

/// A point or vector `[x, y, z]`, in metres where it is a point.
pub type Vec3 = [f64; 3];

/// A row-major 3x3 matrix.
pub type Mat3 = [[f64; 3]; 3];

/// A rotation as a unit quaternion, `(x, y, z, w)` order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// The identity rotation.
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The quaternion's Euclidean norm.
    pub fn norm(&self) -> f64 {
        (self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w).sqrt()
    }
}

impl Validate for Quaternion {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::finite_all(&[self.x, self.y, self.z, self.w])?;
        let norm = self.norm();
        if (norm - 1.0).abs() > limits::UNIT_TOL {
            return Err(ValidationError::new(Violation::NotUnit { norm }));
        }
        Ok(())
    }
}

/// A rigid pose: position in metres and orientation, in the frame named by its container.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    pub position: Vec3,
    pub orientation: Quaternion,
}

impl Validate for Pose {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::point(&self.position).map_err(|e| e.in_field("position"))?;
        self.orientation
            .validate()
            .map_err(|e| e.in_field("orientation"))
    }
}

/// A pose with the frame it is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FramedPose {
    pub frame: Frame,
    pub pose: Pose,
}

impl Validate for FramedPose {
    fn validate(&self) -> Result<(), ValidationError> {
        self.pose.validate().map_err(|e| e.in_field("pose"))
    }
}

/// The pose of frame `child` expressed in frame `parent`: `p_parent = R * p_child + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Transform {
    pub parent: Frame,
    pub child: Frame,
    /// Translation, metres, in `parent`.
    pub translation: Vec3,
    pub rotation: Quaternion,
}

impl Validate for Transform {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.parent == self.child {
            return Err(ValidationError::at(
                "child",
                Violation::Other("a transform must link two different frames".into()),
            ));
        }
        validate::point(&self.translation).map_err(|e| e.in_field("translation"))?;
        self.rotation.validate().map_err(|e| e.in_field("rotation"))
    }
}

/// A triangle mesh. Vertices in metres in `frame`; triangles index into `vertices` and wind
/// counter-clockwise seen from outside; `normals`, when given, are unit and outward, one per
/// vertex.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Mesh {
    pub frame: Frame,
    pub vertices: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normals: Option<Vec<[f32; 3]>>,
}

impl Validate for Mesh {
    fn validate(&self) -> Result<(), ValidationError> {
        let nv = self.vertices.len();
        validate::count(nv, limits::MAX_MESH_VERTICES).map_err(|e| e.in_field("vertices"))?;
        validate::count(self.triangles.len(), limits::MAX_MESH_TRIANGLES)
            .map_err(|e| e.in_field("triangles"))?;
        for (i, v) in self.vertices.iter().enumerate() {
            let p = v.map(f64::from);
            validate::point(&p).map_err(|e| e.in_index(i).in_field("vertices"))?;
        }
        for (i, t) in self.triangles.iter().enumerate() {
            for (j, &index) in t.iter().enumerate() {
                if index as usize >= nv {
                    return Err(ValidationError::new(Violation::IndexOutOfBounds {
                        index: u64::from(index),
                        len: nv,
                    })
                    .in_index(j)
                    .in_index(i)
                    .in_field("triangles"));
                }
            }
        }
        if let Some(normals) = &self.normals {
            if normals.len() != nv {
                return Err(ValidationError::at(
                    "normals",
                    Violation::LengthMismatch {
                        found: normals.len(),
                        expected: nv,
                    },
                ));
            }
            for (i, n) in normals.iter().enumerate() {
                validate::unit(&n.map(f64::from)).map_err(|e| e.in_index(i).in_field("normals"))?;
            }
        }
        Ok(())
    }
}

/// A reference to data held outside the message (a file or URI), pinned by its hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct BlobRef {
    pub uri: String,
    /// Lowercase hex SHA-256 of the referenced bytes.
    pub sha256: String,
}

impl Validate for BlobRef {
    fn validate(&self) -> Result<(), ValidationError> {
        validate::non_empty_text(&self.uri, limits::MAX_TEXT_BYTES)
            .map_err(|e| e.in_field("uri"))?;
        crate::envelope::check_sha256(&self.sha256).map_err(|e| e.in_field("sha256"))
    }
}
