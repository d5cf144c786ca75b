//! Reader of the raw MakeHuman / MPFB2 files under `data/anatomy/makehuman/`.
//!
//! It keeps the trunk-and-limbs subset of the model: the skin (`body` group of `base.obj`),
//! the vertices that define the kept joints, the 192 adult macro targets, the bones of
//! [`KEPT_BONES`] and their skinning weights. The weights of every other bone (fingers, toes,
//! face, eyes, jaw) are added to its nearest kept ancestor, which leaves the skinning
//! unchanged as long as those bones stay at rest; each vertex's weights are then normalised
//! to sum to 1.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::data::{BoneDef, ModelData, SkinWeights, Target};
use super::error::BodyError;
use super::macros::TargetKey;

/// The bones of the model, parents first: trunk, neck and head, arms to the wrist, legs to
/// the foot, and the breast bones.
pub const KEPT_BONES: [&str; 38] = [
    "root",
    "spine05",
    "spine04",
    "spine03",
    "spine02",
    "spine01",
    "neck01",
    "neck02",
    "neck03",
    "head",
    "clavicle.L",
    "shoulder01.L",
    "upperarm01.L",
    "upperarm02.L",
    "lowerarm01.L",
    "lowerarm02.L",
    "wrist.L",
    "clavicle.R",
    "shoulder01.R",
    "upperarm01.R",
    "upperarm02.R",
    "lowerarm01.R",
    "lowerarm02.R",
    "wrist.R",
    "breast.L",
    "breast.R",
    "pelvis.L",
    "upperleg01.L",
    "upperleg02.L",
    "lowerleg01.L",
    "lowerleg02.L",
    "foot.L",
    "pelvis.R",
    "upperleg01.R",
    "upperleg02.R",
    "lowerleg01.R",
    "lowerleg02.R",
    "foot.R",
];

/// The OBJ group that is the skin.
const SKIN_GROUP: &str = "body";

/// Reads the MakeHuman directory `dir` (the `makehuman/` folder of the anatomy data).
pub(crate) fn read(dir: &Path) -> Result<ModelData, BodyError> {
    let obj = read_obj(&dir.join("3dobjs/base.obj"))?;
    let rig = read_json::<BTreeMap<String, RawBone>>(&dir.join("rigs/standard/rig.default.json"))?;
    let weights = read_json::<RawWeights>(&dir.join("rigs/standard/weights.default.json"))?;

    let skin = obj
        .groups
        .get(SKIN_GROUP)
        .ok_or_else(|| BodyError::Rig("no `body` group".into()))?;
    let n_skin = skin.vertices.len();
    if skin
        .vertices
        .iter()
        .enumerate()
        .any(|(i, &v)| v as usize != i)
    {
        return Err(BodyError::Rig(
            "the `body` group is not the leading vertices".into(),
        ));
    }

    // Bones and the vertices they need.
    let index_of: BTreeMap<&str, u16> = KEPT_BONES
        .iter()
        .enumerate()
        .map(|(i, &n)| (n, i as u16))
        .collect();
    let mut raw_sets = Vec::with_capacity(KEPT_BONES.len());
    let mut needed: BTreeSet<u32> = (0..n_skin as u32).collect();
    for name in KEPT_BONES {
        let bone = rig
            .get(name)
            .ok_or_else(|| BodyError::Rig(format!("no bone `{name}`")))?;
        let head = bone.head.vertices(&obj)?;
        let tail = bone.tail.vertices(&obj)?;
        needed.extend(head.iter().chain(&tail));
        raw_sets.push((head, tail));
    }
    let kept: Vec<u32> = needed.into_iter().collect();
    if let Some(&v) = kept.iter().find(|&&v| v as usize >= obj.vertices.len()) {
        return Err(BodyError::Rig(format!(
            "vertex {v} is past the end of base.obj"
        )));
    }
    let remap: BTreeMap<u32, u32> = kept
        .iter()
        .enumerate()
        .map(|(i, &v)| (v, i as u32))
        .collect();
    let map_set = |set: &[u32]| set.iter().map(|v| remap[v]).collect::<Vec<u32>>();
    let mut bones = Vec::with_capacity(KEPT_BONES.len());
    for (name, (head, tail)) in KEPT_BONES.iter().zip(&raw_sets) {
        let raw = &rig[*name];
        let parent = match raw.parent.as_deref() {
            None | Some("") => None,
            Some(p) => Some(*index_of.get(p).ok_or_else(|| {
                BodyError::Rig(format!("parent `{p}` of `{name}` is not a kept bone"))
            })?),
        };
        bones.push(BoneDef {
            name: (*name).to_owned(),
            parent,
            head: map_set(head),
            tail: map_set(tail),
            roll: raw.roll,
        });
    }

    let mut targets = Vec::new();
    for key in TargetKey::all() {
        let path = dir
            .join("targets")
            .join(format!("{}.target.gz", key.path()));
        targets.push(Target {
            key,
            offsets: read_target(&path, &remap, kept.len())?,
        });
    }

    let base = kept.iter().map(|&v| obj.vertices[v as usize]).collect();
    let triangles = skin
        .faces
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    let weights = collapse_weights(&rig, &index_of, &weights.weights, n_skin)?;
    let data = ModelData {
        base,
        n_skin: n_skin as u32,
        triangles,
        targets,
        bones,
        weights,
    };
    data.check().map_err(BodyError::Rig)?;
    Ok(data)
}

/// Sums each bone's weights into its nearest kept ancestor and normalises per vertex.
fn collapse_weights(
    rig: &BTreeMap<String, RawBone>,
    kept: &BTreeMap<&str, u16>,
    raw: &BTreeMap<String, Vec<(u32, f64)>>,
    n_skin: usize,
) -> Result<SkinWeights, BodyError> {
    let mut per_vertex: Vec<BTreeMap<u16, f64>> = vec![BTreeMap::new(); n_skin];
    for (bone, entries) in raw {
        let mut name = bone.as_str();
        let joint = loop {
            if let Some(&j) = kept.get(name) {
                break j;
            }
            name = rig
                .get(name)
                .and_then(|b| b.parent.as_deref())
                .filter(|p| !p.is_empty())
                .ok_or_else(|| BodyError::Rig(format!("bone `{bone}` has no kept ancestor")))?;
        };
        for &(v, w) in entries {
            if (v as usize) < n_skin {
                *per_vertex[v as usize].entry(joint).or_default() += w;
            }
        }
    }
    let mut out = SkinWeights {
        start: vec![0],
        joint: Vec::new(),
        weight: Vec::new(),
    };
    for (v, map) in per_vertex.iter().enumerate() {
        let total: f64 = map.values().sum();
        if !total.is_finite() || total <= 0.0 {
            return Err(BodyError::Rig(format!(
                "skin vertex {v} has no skinning weight"
            )));
        }
        for (&j, &w) in map {
            out.joint.push(j);
            out.weight.push((w / total) as f32);
        }
        out.start.push(out.joint.len() as u32);
    }
    Ok(out)
}

/// What `read_obj` keeps of `base.obj`.
struct Obj {
    /// Vertices in [`super::data::BASE_UNIT_M`].
    vertices: Vec<[i32; 3]>,
    groups: BTreeMap<String, Group>,
}

#[derive(Default)]
struct Group {
    /// Distinct vertices of the group's faces, sorted.
    vertices: Vec<u32>,
    /// Quads of the group (0-based vertex indices).
    faces: Vec<[u32; 4]>,
}

fn read_obj(path: &Path) -> Result<Obj, BodyError> {
    let file = std::fs::File::open(path).map_err(|e| BodyError::io(path, e))?;
    let mut vertices = Vec::new();
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    let mut current: Option<String> = None;
    for (n, line) in BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| BodyError::io(path, e))?;
        let bad = |reason: String| BodyError::Source {
            path: path.into(),
            line: n + 1,
            reason,
        };
        let mut parts = line.split_whitespace();
        match parts.next() {
            Some("v") => {
                let mut v = [0i32; 3];
                for c in &mut v {
                    let s = parts
                        .next()
                        .ok_or_else(|| bad("vertex needs 3 coordinates".into()))?;
                    *c =
                        fixed(s, 4).ok_or_else(|| bad(format!("`{s}` is not on the 1e-4 grid")))?;
                }
                vertices.push(v);
            }
            Some("g") => current = parts.next().map(str::to_owned),
            Some("f") => {
                let name = current
                    .clone()
                    .ok_or_else(|| bad("face outside a group".into()))?;
                let mut quad = [0u32; 4];
                let mut count = 0;
                for token in parts {
                    let index = token.split('/').next().and_then(|s| s.parse::<u32>().ok());
                    let index = index
                        .filter(|&i| i >= 1)
                        .ok_or_else(|| bad(format!("bad face vertex `{token}`")))?;
                    if count == 4 {
                        return Err(bad("only quads are supported".into()));
                    }
                    quad[count] = index - 1;
                    count += 1;
                }
                if count != 4 {
                    return Err(bad("only quads are supported".into()));
                }
                groups.entry(name).or_default().faces.push(quad);
            }
            _ => {}
        }
    }
    for g in groups.values_mut() {
        let set: BTreeSet<u32> = g.faces.iter().flatten().copied().collect();
        g.vertices = set.into_iter().collect();
    }
    Ok(Obj { vertices, groups })
}

/// Reads a `.target.gz` into dense offsets over the kept vertices.
fn read_target(
    path: &Path,
    remap: &BTreeMap<u32, u32>,
    n: usize,
) -> Result<Vec<[i16; 3]>, BodyError> {
    let file = std::fs::File::open(path).map_err(|e| BodyError::io(path, e))?;
    let reader = BufReader::new(flate2::read::GzDecoder::new(file));
    let mut offsets = vec![[0i16; 3]; n];
    for (n, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| BodyError::io(path, e))?;
        let bad = |reason: String| BodyError::Source {
            path: path.into(),
            line: n + 1,
            reason,
        };
        let mut parts = line.split_whitespace();
        let Some(index) = parts.next() else { continue };
        let index: u32 = index
            .parse()
            .map_err(|_| bad(format!("bad index `{index}`")))?;
        let mut d = [0i16; 3];
        for c in &mut d {
            let s = parts
                .next()
                .ok_or_else(|| bad("offset needs 3 components".into()))?;
            let v = fixed(s, 3).ok_or_else(|| bad(format!("`{s}` is not on the 1e-3 grid")))?;
            *c = i16::try_from(v).map_err(|_| bad(format!("offset `{s}` is out of range")))?;
        }
        if let Some(&k) = remap.get(&index) {
            offsets[k as usize] = d;
        }
    }
    Ok(offsets)
}

/// `s` as an integer count of `10^-decimals`, if it lies on that grid.
fn fixed(s: &str, decimals: i32) -> Option<i32> {
    let x: f64 = s.parse().ok()?;
    let scaled = x * 10f64.powi(decimals);
    let r = scaled.round();
    ((scaled - r).abs() < 1e-6 && r.abs() < f64::from(i32::MAX)).then_some(r as i32)
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, BodyError> {
    let bytes = std::fs::read(path).map_err(|e| BodyError::io(path, e))?;
    serde_json::from_slice(&bytes).map_err(|source| BodyError::Json {
        path: PathBuf::from(path),
        source,
    })
}

#[derive(Deserialize)]
struct RawBone {
    /// Parent bone; absent or empty for the root.
    parent: Option<String>,
    head: RawAnchor,
    tail: RawAnchor,
    roll: f64,
}

#[derive(Deserialize)]
#[serde(tag = "strategy")]
enum RawAnchor {
    #[serde(rename = "CUBE")]
    Cube { cube_name: String },
    #[serde(rename = "VERTEX")]
    Vertex { vertex_index: u32 },
    #[serde(rename = "MEAN")]
    Mean { vertex_indices: Vec<u32> },
}

impl RawAnchor {
    /// The sorted vertex set whose mean is the anchor.
    fn vertices(&self, obj: &Obj) -> Result<Vec<u32>, BodyError> {
        let set: BTreeSet<u32> = match self {
            RawAnchor::Cube { cube_name } => obj
                .groups
                .get(cube_name)
                .ok_or_else(|| BodyError::Rig(format!("no joint cube `{cube_name}`")))?
                .vertices
                .iter()
                .copied()
                .collect(),
            RawAnchor::Vertex { vertex_index } => [*vertex_index].into(),
            RawAnchor::Mean { vertex_indices } => vertex_indices.iter().copied().collect(),
        };
        if set.is_empty() {
            return Err(BodyError::Rig("an anchor has no vertices".into()));
        }
        Ok(set.into_iter().collect())
    }
}

#[derive(Deserialize)]
struct RawWeights {
    weights: BTreeMap<String, Vec<(u32, f64)>>,
}

#[cfg(test)]
mod tests {
    use super::fixed;

    #[test]
    fn fixed_reads_decimals_on_the_grid() {
        assert_eq!(fixed("-.016", 3), Some(-16));
        assert_eq!(fixed("6.886", 3), Some(6886));
        assert_eq!(fixed("0", 3), Some(0));
        assert_eq!(fixed("-0.3492", 4), Some(-3492));
        assert_eq!(fixed("0.00012", 3), None);
        assert_eq!(fixed("x", 3), None);
    }
}
