//! The model's definition: what the raw MakeHuman reader produces and the asset stores.
//!
//! Coordinates are integers on the grids of the MakeHuman files, so that the raw reader and
//! the asset decoder produce identical values: base vertices in units of [`BASE_UNIT_M`]
//! (the OBJ's 4 decimals of a decimetre) and target offsets in units of [`TARGET_UNIT_M`]
//! (the targets' 3 decimals of a decimetre). Axes are MakeHuman's, which are the `body`
//! axes: +x the subject's left, +y superior, +z anterior; the origin is MakeHuman's.

use super::macros::TargetKey;

/// Metres per base-vertex unit (1e-4 dm).
pub const BASE_UNIT_M: f64 = 1e-5;
/// Metres per target-offset unit (1e-3 dm).
pub const TARGET_UNIT_M: f64 = 1e-4;

/// One macro target: a dense offset per model vertex.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Target {
    pub key: TargetKey,
    /// Offsets in [`TARGET_UNIT_M`], one per model vertex.
    pub offsets: Vec<[i16; 3]>,
}

/// One bone of the rig. Its head and tail are the means of vertex sets.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BoneDef {
    pub name: String,
    /// Index of the parent bone, which comes earlier; `None` for the root.
    pub parent: Option<u16>,
    /// Model-vertex indices whose mean is the head (sorted, non-empty).
    pub head: Vec<u32>,
    /// Model-vertex indices whose mean is the tail (sorted, non-empty).
    pub tail: Vec<u32>,
    /// Blender bone roll about the bone's own y axis, radians.
    pub roll: f64,
}

/// Skinning weights of the skin vertices, compressed-row: vertex `v` has the entries
/// `start[v]..start[v + 1]` of `joint` and `weight`, sorted by joint, summing to 1.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SkinWeights {
    pub start: Vec<u32>,
    pub joint: Vec<u16>,
    pub weight: Vec<f32>,
}

/// The whole model definition.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ModelData {
    /// Base vertices in [`BASE_UNIT_M`]; the first `n_skin` are the skin.
    pub base: Vec<[i32; 3]>,
    pub n_skin: u32,
    /// Skin triangles, counter-clockwise seen from outside, indexing the skin vertices.
    pub triangles: Vec<[u32; 3]>,
    pub targets: Vec<Target>,
    /// Bones, parents first.
    pub bones: Vec<BoneDef>,
    pub weights: SkinWeights,
}

impl ModelData {
    /// Checks the invariants the evaluation relies on, so that a decoded asset can never
    /// index out of bounds.
    pub fn check(&self) -> Result<(), String> {
        let nv = self.base.len();
        let ns = self.n_skin as usize;
        if ns == 0 || ns > nv {
            return Err(format!("{ns} skin vertices of {nv}"));
        }
        if let Some(t) = self
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= ns))
        {
            return Err(format!(
                "triangle {t:?} indexes past the {ns} skin vertices"
            ));
        }
        if let Some(t) = self.targets.iter().find(|t| t.offsets.len() != nv) {
            return Err(format!(
                "target {} has {} offsets for {nv} vertices",
                t.key.path(),
                t.offsets.len()
            ));
        }
        if self.bones.is_empty() || self.bones[0].parent.is_some() {
            return Err("the first bone must be the root".into());
        }
        for (i, b) in self.bones.iter().enumerate() {
            if i > 0 && b.parent.is_none_or(|p| p as usize >= i) {
                return Err(format!(
                    "bone {} must have a parent listed before it",
                    b.name
                ));
            }
            for set in [&b.head, &b.tail] {
                if set.is_empty() || set.iter().any(|&v| v as usize >= nv) {
                    return Err(format!("bone {}: bad vertex set {set:?}", b.name));
                }
            }
            if !b.roll.is_finite() {
                return Err(format!("bone {}: roll is not finite", b.name));
            }
        }
        let w = &self.weights;
        if w.start.len() != ns + 1
            || w.start[0] != 0
            || w.start.windows(2).any(|p| p[0] > p[1])
            || w.start[ns] as usize != w.joint.len()
            || w.joint.len() != w.weight.len()
        {
            return Err("malformed skinning-weight table".into());
        }
        if w.joint.iter().any(|&j| j as usize >= self.bones.len()) {
            return Err("a skinning weight names a missing bone".into());
        }
        if w.weight.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err("a skinning weight is negative or not finite".into());
        }
        for (v, range) in w.start.windows(2).enumerate() {
            let total: f32 = w.weight[range[0] as usize..range[1] as usize].iter().sum();
            if total <= 0.0 {
                return Err(format!("skin vertex {v} has no skinning weight"));
            }
        }
        Ok(())
    }
}
