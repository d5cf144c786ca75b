//! The body model: shape blending, rest rig, forward kinematics and linear blend skinning.

use std::path::Path;

use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use same_schemas::{Frame, MacroParameters, Quaternion, Rig, RigJoint};

use super::data::{BASE_UNIT_M, ModelData, TARGET_UNIT_M};
use super::error::BodyError;
use super::macros::MacroWeights;
use super::skeleton::bone_rotation;
use super::transform::JointTransform;
use super::{asset, source};

/// One joint's skinning transform `G_rest⁻¹ G_pose`: column-convention linear part and
/// translation.
type Skinning = (Matrix3<f64>, Vector3<f64>);

/// Coefficients below this are treated as zero (round-off of the weight products).
const MIN_COEFFICIENT: f64 = 1e-9;

/// The committed asset's bytes.
const COMMITTED_ASSET: &[u8] = include_bytes!("../../assets/body_model_v1.bin");

/// The MakeHuman trunk-and-limbs body model.
///
/// Positions are metres in the *model frame*: MakeHuman's axes, which are the `body` axes
/// (+x the subject's left, +y superior, +z anterior), with MakeHuman's origin.
///
/// Two models are equal when their definitions are identical: the raw reader and the asset
/// decoder produce the same integers.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyModel {
    data: ModelData,
}

impl BodyModel {
    /// The committed asset, compiled into the binary: run time needs no file.
    pub fn committed() -> Result<Self, BodyError> {
        Self::from_asset_bytes(COMMITTED_ASSET)
    }

    /// Lowercase hex SHA-256 of the committed asset (what a fit to it depends on).
    pub fn committed_sha256() -> String {
        same_schemas::digest::sha256_hex(COMMITTED_ASSET)
    }

    /// Loads the committed asset at `path` (see [`asset`] for the format).
    pub fn load(path: &Path) -> Result<Self, BodyError> {
        let bytes = std::fs::read(path).map_err(|e| BodyError::io(path, e))?;
        Self::from_asset_bytes(&bytes)
    }

    /// Decodes an asset held in memory.
    pub fn from_asset_bytes(bytes: &[u8]) -> Result<Self, BodyError> {
        Ok(BodyModel {
            data: asset::decode(bytes)?,
        })
    }

    /// Reads the raw MakeHuman files of `makehuman_dir` (`data/anatomy/makehuman` of the
    /// shared data). Only the asset builder and the tests need this.
    pub fn from_makehuman(makehuman_dir: &Path) -> Result<Self, BodyError> {
        Ok(BodyModel {
            data: source::read(makehuman_dir)?,
        })
    }

    /// Number of joints (bones) of the rig.
    pub fn joint_count(&self) -> usize {
        self.data.bones.len()
    }

    /// Joint names, parents first (MakeHuman default-rig bone names).
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.data.bones.iter().map(|b| b.name.as_str())
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.data.bones.iter().position(|b| b.name == name)
    }

    /// Parent of each joint; `None` for the root.
    pub fn joint_parent(&self, joint: usize) -> Option<usize> {
        self.data
            .bones
            .get(joint)
            .and_then(|b| b.parent)
            .map(usize::from)
    }

    /// Skin triangles, counter-clockwise seen from outside, indexing the skin vertices.
    pub fn skin_triangles(&self) -> &[[u32; 3]] {
        &self.data.triangles
    }

    /// Number of skin vertices.
    pub fn skin_vertex_count(&self) -> usize {
        self.data.n_skin as usize
    }

    /// The body of `macros` in its rest pose: base plus the blended macro targets, and the
    /// rest rig computed from the blended vertices.
    pub fn shape(&self, macros: &MacroParameters) -> Result<ShapedBody<'_>, BodyError> {
        let weights = MacroWeights::new(macros)?;
        let mut acc: Vec<Vector3<f64>> = self
            .data
            .base
            .iter()
            .map(|v| Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])) * BASE_UNIT_M)
            .collect();
        for target in &self.data.targets {
            let c = target.key.coefficient(&weights);
            if c.abs() < MIN_COEFFICIENT {
                continue;
            }
            let scale = c * TARGET_UNIT_M;
            for (p, d) in acc.iter_mut().zip(&target.offsets) {
                *p += Vector3::new(f64::from(d[0]), f64::from(d[1]), f64::from(d[2])) * scale;
            }
        }
        let mean = |set: &[u32]| {
            set.iter().map(|&i| acc[i as usize]).sum::<Vector3<f64>>() / set.len() as f64
        };
        let mut joints = Vec::with_capacity(self.data.bones.len());
        for bone in &self.data.bones {
            let head = mean(&bone.head);
            let tail = mean(&bone.tail);
            let rotation = bone_rotation(&head, &tail, bone.roll)
                .map_err(|e| BodyError::Rig(format!("bone {}: {e}", bone.name)))?;
            joints.push(RestJoint {
                head: Point3::from(head),
                tail: Point3::from(tail),
                frame: JointTransform::rigid(rotation, head)?,
            });
        }
        acc.truncate(self.data.n_skin as usize);
        Ok(ShapedBody {
            model: self,
            skin: acc.into_iter().map(Point3::from).collect(),
            rest: joints,
        })
    }
}

/// A joint of the rest rig, model frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestJoint {
    /// Head (the joint's pivot), metres.
    pub head: Point3<f64>,
    /// Tail, metres.
    pub tail: Point3<f64>,
    /// `G_rest`: the bone frame (y from head to tail, Blender roll) placed at the head.
    pub frame: JointTransform,
}

/// A pose: local joint rotations and the placement of the model in `world`.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Model frame to `world` (`W`), applied after the kinematic chain.
    pub placement: JointTransform,
    /// Rotation of each joint about its head, in the joint's rest frame; one per joint.
    pub rotations: Vec<UnitQuaternion<f64>>,
}

impl Pose {
    /// The rest pose of a rig of `joints` joints, placed by `placement`.
    pub fn rest(joints: usize, placement: JointTransform) -> Self {
        Pose {
            placement,
            rotations: vec![UnitQuaternion::identity(); joints],
        }
    }
}

/// A shaped body in its rest pose, model frame.
#[derive(Debug, Clone)]
pub struct ShapedBody<'m> {
    model: &'m BodyModel,
    skin: Vec<Point3<f64>>,
    rest: Vec<RestJoint>,
}

impl<'m> ShapedBody<'m> {
    /// The model this body was shaped from.
    pub fn model(&self) -> &'m BodyModel {
        self.model
    }

    /// Skin vertices at rest, metres, model frame.
    pub fn skin(&self) -> &[Point3<f64>] {
        &self.skin
    }

    /// Rest joints, in the model's joint order.
    pub fn rest_joints(&self) -> &[RestJoint] {
        &self.rest
    }

    /// The same body with every rest skin vertex moved by `offsets` (metres, model frame)
    /// and the rest rig unchanged: shape beyond the macro parameters (the synthetic
    /// renderer's shape noise and extrapolated weight).
    pub fn displaced(&self, offsets: &[Vector3<f64>]) -> Result<ShapedBody<'m>, BodyError> {
        if offsets.len() != self.skin.len() {
            return Err(BodyError::Pose(format!(
                "{} skin offsets for {} vertices",
                offsets.len(),
                self.skin.len()
            )));
        }
        Ok(ShapedBody {
            model: self.model,
            skin: self.skin.iter().zip(offsets).map(|(p, d)| p + d).collect(),
            rest: self.rest.clone(),
        })
    }

    /// Stature: the vertical (y) extent of the skin, metres.
    pub fn stature(&self) -> f64 {
        let (lo, hi) = self
            .skin
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.y), hi.max(p.y))
            });
        hi - lo
    }

    /// The rest rig as a schema [`Rig`] in `frame`, after mapping every point by `to_frame`
    /// (the identity for the model frame itself).
    pub fn rest_rig(&self, frame: Frame, to_frame: &JointTransform) -> Rig {
        let frames: Vec<JointTransform> =
            self.rest.iter().map(|j| j.frame.then(to_frame)).collect();
        let tails: Vec<Point3<f64>> = self.rest.iter().map(|j| to_frame.apply(&j.tail)).collect();
        schema_rig(self.model, frame, &frames, &tails)
    }

    /// Forward kinematics: `G_pose` of every joint, in the row-vector convention,
    /// `G_pose_j = P_j G_rest_j G_rest_parent^{-1} G_pose_parent` and
    /// `G_pose_root = P_root G_rest_root W`, where `P_j` is the joint's local rotation and
    /// `W` the placement.
    pub fn forward_kinematics(&self, pose: &Pose) -> Result<Vec<JointTransform>, BodyError> {
        let n = self.rest.len();
        if pose.rotations.len() != n {
            return Err(BodyError::Pose(format!(
                "{} rotations for {n} joints",
                pose.rotations.len()
            )));
        }
        let mut global: Vec<JointTransform> = Vec::with_capacity(n);
        for (j, joint) in self.rest.iter().enumerate() {
            let local = JointTransform::rigid(pose.rotations[j], Vector3::zeros())?;
            let g = match self.model.joint_parent(j) {
                None => local.then(&joint.frame).then(&pose.placement),
                Some(p) => local
                    .then(&joint.frame)
                    .then(&self.rest[p].frame.inverse())
                    .then(&global[p]),
            };
            global.push(g);
        }
        Ok(global)
    }

    /// Poses the body: forward kinematics, then linear blend skinning of the skin.
    pub fn pose(&self, pose: &Pose) -> Result<PosedBody<'_>, BodyError> {
        let global = self.forward_kinematics(pose)?;
        let mut skin = Vec::new();
        self.skin_into(&global, &mut skin)?;
        let tails = self
            .rest
            .iter()
            .zip(&global)
            .map(|(j, g)| j.frame.inverse().then(g).apply(&j.tail))
            .collect();
        Ok(PosedBody {
            model: self.model,
            global,
            tails,
            skin,
        })
    }

    /// Linear blend skinning into `out` (cleared first):
    /// `[v' 1] = [v 1] Σ_j w_vj G_rest_j^{-1} G_pose_j`, with the weights renormalised in f64.
    /// `global` is the output of [`forward_kinematics`](Self::forward_kinematics), one
    /// transform per joint. No allocation beyond `out` and one matrix per joint.
    pub fn skin_into(
        &self,
        global: &[JointTransform],
        out: &mut Vec<Point3<f64>>,
    ) -> Result<(), BodyError> {
        let skinning = self.skinning_matrices(global)?;
        out.clear();
        out.reserve(self.skin.len());
        out.extend((0..self.skin.len()).map(|v| self.skin_vertex(&skinning, v)));
        Ok(())
    }

    /// Linear blend skinning of the skin vertices `vertices` only, into `out` (cleared first),
    /// in the order given; the same rule as [`skin_into`](Self::skin_into).
    pub fn skin_vertices_into(
        &self,
        global: &[JointTransform],
        vertices: &[u32],
        out: &mut Vec<Point3<f64>>,
    ) -> Result<(), BodyError> {
        if let Some(&bad) = vertices.iter().find(|&&v| v as usize >= self.skin.len()) {
            return Err(BodyError::Pose(format!(
                "skin vertex {bad} of {}",
                self.skin.len()
            )));
        }
        let skinning = self.skinning_matrices(global)?;
        out.clear();
        out.extend(
            vertices
                .iter()
                .map(|&v| self.skin_vertex(&skinning, v as usize)),
        );
        Ok(())
    }

    /// `G_rest_j^{-1} G_pose_j` of every joint as column-convention linear part and
    /// translation.
    fn skinning_matrices(&self, global: &[JointTransform]) -> Result<Vec<Skinning>, BodyError> {
        if global.len() != self.rest.len() {
            return Err(BodyError::Pose(format!(
                "{} joint transforms for {} joints",
                global.len(),
                self.rest.len()
            )));
        }
        Ok(self
            .rest
            .iter()
            .zip(global)
            .map(|(j, g)| {
                let s = j.frame.inverse().then(g);
                (s.linear(), *s.translation())
            })
            .collect())
    }

    /// One skinned vertex; `v` is a valid skin index.
    fn skin_vertex(&self, skinning: &[Skinning], v: usize) -> Point3<f64> {
        let w = &self.model.data.weights;
        let mut a = Matrix3::zeros();
        let mut t = Vector3::zeros();
        let mut total = 0.0;
        for k in w.start[v] as usize..w.start[v + 1] as usize {
            let (m, tr) = &skinning[w.joint[k] as usize];
            let wk = f64::from(w.weight[k]);
            a += m * wk;
            t += tr * wk;
            total += wk;
        }
        // The stored f32 weights sum to 1 only to f32 precision.
        Point3::from((a * self.skin[v].coords + t) / total)
    }
}

/// A posed body in `world`.
#[derive(Debug, Clone)]
pub struct PosedBody<'m> {
    model: &'m BodyModel,
    global: Vec<JointTransform>,
    tails: Vec<Point3<f64>>,
    skin: Vec<Point3<f64>>,
}

impl PosedBody<'_> {
    /// Posed skin vertices, metres, `world`.
    pub fn skin(&self) -> &[Point3<f64>] {
        &self.skin
    }

    /// `G_pose` of every joint.
    pub fn joint_transforms(&self) -> &[JointTransform] {
        &self.global
    }

    /// The posed rig as a schema [`Rig`] in `world`.
    pub fn rig(&self) -> Rig {
        schema_rig(self.model, Frame::World, &self.global, &self.tails)
    }
}

/// A schema rig whose heads and orientations are those of `frames` (bone frame to `frame`).
fn schema_rig(
    model: &BodyModel,
    frame: Frame,
    frames: &[JointTransform],
    tails: &[Point3<f64>],
) -> Rig {
    let joints = model
        .data
        .bones
        .iter()
        .zip(frames.iter().zip(tails))
        .map(|(bone, (g, tail))| {
            let q = g.rotation();
            RigJoint {
                name: bone.name.clone(),
                parent: bone.parent.map(u32::from),
                head: (*g.translation()).into(),
                tail: tail.coords.into(),
                orientation: Quaternion {
                    x: q.i,
                    y: q.j,
                    z: q.k,
                    w: q.w,
                },
            }
        })
        .collect();
    Rig { frame, joints }
}
