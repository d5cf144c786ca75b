//! Foxglove scenes of an anatomy hypothesis and its probe initializations.
//!
//! [`anatomy_scene`] draws, in frame `world`: the skin when given, every organ's mesh (or a
//! small sphere at its centroid when it has none) in a fixed colour per organ, the bones, and
//! per probe target the candidate probe poses as arrows (tip at the skin contact, pointing
//! along the probe axis into the patient), `p_tar` as a sphere and the search region as a
//! flattened ellipsoid on the skin. [`body_frame`] gives the ACS as a `foxglove.FrameTransform`
//! (`world` -> `body`). Meshes are decimated deterministically to stay small.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use same_schemas::vocab::organs;
use same_schemas::{
    AnatomyState, AnyMessage, Mesh, OrganKey, ProbeInitialization, SearchRegion, SessionId, Vec3,
};
use sha2::{Digest, Sha256};

use crate::foxglove::{
    ArrowPrimitive, Color, FrameTransform, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Time, TriangleListPrimitive, Vector3,
};

/// Topic of the scene channel in a recording.
pub const SCENE_TOPIC: &str = "/same/scene";
/// Topic of the transform channel in a recording.
pub const TRANSFORM_TOPIC: &str = "/same/tf";

/// The frame SAMe's geometry is drawn in.
const WORLD: &str = "world";

/// Limits and sizes of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneOptions {
    /// Most triangles drawn per organ or bone.
    pub max_triangles_per_organ: usize,
    /// Most triangles drawn of the skin.
    pub max_skin_triangles: usize,
    /// Length of a probe arrow, metres.
    pub arrow_length_m: f64,
    /// Diameter of the `p_tar` sphere and of organ centroid markers, metres.
    pub marker_diameter_m: f64,
    /// Thickness of a search-region ellipsoid along the skin normal, metres.
    pub region_thickness_m: f64,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            max_triangles_per_organ: 2_000,
            max_skin_triangles: 10_000,
            arrow_length_m: 0.08,
            marker_diameter_m: 0.012,
            region_thickness_m: 0.002,
        }
    }
}

const SKIN: Color = Color {
    r: 0.93,
    g: 0.78,
    b: 0.67,
    a: 0.25,
};
const BONE: Color = Color {
    r: 0.95,
    g: 0.93,
    b: 0.85,
    a: 0.9,
};
const TARGET: Color = Color {
    r: 0.9,
    g: 0.1,
    b: 0.1,
    a: 1.0,
};
const REGION: Color = Color {
    r: 1.0,
    g: 0.85,
    b: 0.1,
    a: 0.45,
};
const BEST_PROBE: Color = Color {
    r: 0.1,
    g: 0.8,
    b: 0.3,
    a: 1.0,
};
const OTHER_PROBE: Color = Color {
    r: 0.2,
    g: 0.5,
    b: 0.9,
    a: 0.6,
};

/// The colour of an organ: hues spread by the golden angle over the organ's position in the
/// vocabulary, so each organ keeps its colour across recordings.
pub fn organ_color(organ: OrganKey) -> Color {
    let index = organs()
        .iter()
        .position(|o| o.key == organ.as_str())
        .unwrap_or(0);
    let hue = (index as f64 * 0.618_033_988_749_895).fract();
    hsv(hue, 0.65, 0.9, 0.8)
}

fn hsv(h: f64, s: f64, v: f64, a: f64) -> Color {
    let sector = (h * 6.0).floor();
    let f = h * 6.0 - sector;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    let (r, g, b) = match sector as u8 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    Color { r, g, b, a }
}

/// The scene of an anatomy state, its probe initializations and optionally the skin.
/// Timestamps are the anatomy's publish time.
pub fn anatomy_scene(
    anatomy: &AnatomyState,
    probes: &[ProbeInitialization],
    skin: Option<&Mesh>,
    options: &SceneOptions,
) -> SceneUpdate {
    let stamp = Time::from_ns(anatomy.envelope.publish_time_ns);
    let mut entities = Vec::new();
    if let Some(skin) = skin {
        entities.push(skin_entity(skin, stamp, options));
    }
    entities.extend(anatomy_entities(anatomy, stamp, options));
    for probe in probes {
        entities.extend(probe_entities(probe, stamp, options));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// The skin as entity `skin`, decimated to the options' skin budget.
pub fn skin_entity(skin: &Mesh, stamp: Time, options: &SceneOptions) -> SceneEntity {
    let mut e = SceneEntity::new(stamp, WORLD, "skin".into());
    e.triangles
        .push(triangles(skin, options.max_skin_triangles, SKIN));
    e
}

/// Every organ (`organ/<key>`: its mesh, or a centroid marker) and bone (`bone/<key>`).
pub fn anatomy_entities(
    anatomy: &AnatomyState,
    stamp: Time,
    options: &SceneOptions,
) -> Vec<SceneEntity> {
    let mut entities = Vec::new();
    for organ in &anatomy.organs {
        let mut e = SceneEntity::new(stamp, WORLD, format!("organ/{}", organ.organ));
        let color = organ_color(organ.organ);
        match &organ.mesh {
            Some(mesh) => e
                .triangles
                .push(triangles(mesh, options.max_triangles_per_organ, color)),
            None => e
                .spheres
                .push(marker(organ.centroid, options.marker_diameter_m, color)),
        }
        entities.push(e);
    }
    for bone in &anatomy.bones {
        let mut e = SceneEntity::new(stamp, WORLD, format!("bone/{}", bone.bone));
        e.triangles
            .push(triangles(&bone.mesh, options.max_triangles_per_organ, BONE));
        entities.push(e);
    }
    entities
}

/// Per probe target (`probe_init/<organ>/<location>`): the candidate poses as arrows, `p_tar`
/// as a sphere and the search region as a flattened ellipsoid.
pub fn probe_entities(
    probe: &ProbeInitialization,
    stamp: Time,
    options: &SceneOptions,
) -> Vec<SceneEntity> {
    let mut entities = Vec::new();
    for target in &probe.targets {
        let id = format!("probe_init/{}/{}", probe.organ, target.location);
        let mut e = SceneEntity::new(stamp, WORLD, id);
        e.spheres
            .push(marker(target.p_tar, options.marker_diameter_m, TARGET));
        if let Some(region) = &target.search_region {
            e.spheres
                .push(search_region(region, options.region_thickness_m));
        }
        for c in &target.candidates {
            let color = if c.rank == 1 { BEST_PROBE } else { OTHER_PROBE };
            e.arrows.push(probe_arrow(
                c.contact,
                &c.pose.orientation,
                options.arrow_length_m,
                color,
            ));
        }
        entities.push(e);
    }
    entities
}

/// A scene message to record, with its topic.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneMessage {
    /// On [`SCENE_TOPIC`].
    Update(SceneUpdate),
    /// On [`TRANSFORM_TOPIC`].
    Transform(FrameTransform),
}

/// Turns the pipeline messages of a live stream into Foxglove scene messages, small: the skin
/// comes from each `BodyState`, the organs and the body frame from each `AnatomyState`, the
/// probe arrows and targets from each `ProbeInitialization`, and an entity whose geometry
/// was already sent into the same file is not sent again (Foxglove keeps entities until
/// they are replaced or deleted).
#[derive(Debug, Default)]
pub struct SceneRecorder {
    options: SceneOptions,
    /// Per session: the file the scene goes to, and the digest of each entity sent into it.
    sent: BTreeMap<SessionId, (PathBuf, BTreeMap<String, [u8; 32]>)>,
}

impl SceneRecorder {
    /// A recorder drawing with `options`.
    pub fn new(options: SceneOptions) -> Self {
        Self {
            options,
            sent: BTreeMap::new(),
        }
    }

    /// The scene messages that `message` adds, for the recording file `file` of its session.
    /// Messages of other kinds add none.
    pub fn scene_of(&mut self, file: &Path, message: &AnyMessage) -> Vec<SceneMessage> {
        let stamp = Time::from_ns(message.envelope().publish_time_ns);
        let (entities, transform) = match message {
            AnyMessage::Body(b) => (vec![skin_entity(&b.skin, stamp, &self.options)], None),
            AnyMessage::Anatomy(a) => (
                anatomy_entities(a, stamp, &self.options),
                Some(body_frame(a)),
            ),
            AnyMessage::ProbeInit(p) => (probe_entities(p, stamp, &self.options), None),
            _ => return Vec::new(),
        };
        let session = message.envelope().route.session.clone();
        let slot = self
            .sent
            .entry(session)
            .or_insert_with(|| (file.to_path_buf(), BTreeMap::new()));
        if slot.0 != file {
            // A new file of the session: it starts with no entity.
            *slot = (file.to_path_buf(), BTreeMap::new());
        }
        let sent = &mut slot.1;
        let entities: Vec<SceneEntity> = entities
            .into_iter()
            .filter(|e| {
                let digest = geometry_digest(e);
                sent.insert(e.id.clone(), digest) != Some(digest)
            })
            .collect();
        let mut out = Vec::new();
        out.extend(transform.map(SceneMessage::Transform));
        if !entities.is_empty() {
            out.push(SceneMessage::Update(SceneUpdate {
                deletions: Vec::new(),
                entities,
            }));
        }
        out
    }
}

/// SHA-256 of an entity's JSON without its timestamp: equal for equal geometry.
fn geometry_digest(entity: &SceneEntity) -> [u8; 32] {
    let mut e = entity.clone();
    e.timestamp = Time::default();
    let bytes = serde_json::to_vec(&e).unwrap_or_default();
    Sha256::digest(bytes).into()
}

/// The ACS (`body` in `world`) as a Foxglove transform, stamped with the anatomy's publish time.
pub fn body_frame(anatomy: &AnatomyState) -> FrameTransform {
    let acs = &anatomy.acs;
    FrameTransform {
        timestamp: Time::from_ns(anatomy.envelope.publish_time_ns),
        parent_frame_id: acs.parent.as_str().to_owned(),
        child_frame_id: acs.child.as_str().to_owned(),
        translation: vector(acs.translation),
        rotation: quaternion(&acs.rotation),
    }
}

/// A triangle list of at most `cap` triangles: every k-th triangle for the smallest k that
/// fits, with only the vertices they use, in first-use order.
fn triangles(mesh: &Mesh, cap: usize, color: Color) -> TriangleListPrimitive {
    let stride = mesh.triangles.len().div_ceil(cap.max(1)).max(1);
    let mut remap = vec![u32::MAX; mesh.vertices.len()];
    let mut points = Vec::new();
    let mut indices = Vec::new();
    for tri in mesh.triangles.iter().step_by(stride) {
        for &v in tri {
            let v = v as usize;
            let (Some(slot), Some(p)) = (remap.get_mut(v), mesh.vertices.get(v)) else {
                continue;
            };
            if *slot == u32::MAX {
                *slot = u32::try_from(points.len()).unwrap_or(u32::MAX);
                points.push(Point3 {
                    x: f64::from(p[0]),
                    y: f64::from(p[1]),
                    z: f64::from(p[2]),
                });
            }
            indices.push(*slot);
        }
    }
    // A triangle with an out-of-range vertex leaves a partial triple: drop the tail.
    indices.truncate(indices.len() - indices.len() % 3);
    TriangleListPrimitive {
        pose: Pose::default(),
        points,
        color,
        colors: Vec::new(),
        indices,
    }
}

fn marker(at: Vec3, diameter: f64, color: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: Pose {
            position: vector(at),
            orientation: Quaternion::default(),
        },
        size: Vector3 {
            x: diameter,
            y: diameter,
            z: diameter,
        },
        color,
    }
}

/// The search region as an ellipsoid: semi-axes along the major axis and its perpendicular
/// tangent, `thickness` metres along the skin normal.
fn search_region(region: &SearchRegion, thickness: f64) -> SpherePrimitive {
    let n = normalize(region.normal);
    let major = normalize(sub(region.major_axis, scale(n, dot(region.major_axis, n))));
    let minor = cross(n, major);
    let rotation = matrix_to_quaternion([
        [major[0], minor[0], n[0]],
        [major[1], minor[1], n[1]],
        [major[2], minor[2], n[2]],
    ]);
    SpherePrimitive {
        pose: Pose {
            position: vector(region.center),
            orientation: rotation,
        },
        size: Vector3 {
            x: 2.0 * region.semi_axes_m[0],
            y: 2.0 * region.semi_axes_m[1],
            z: thickness,
        },
        color: REGION,
    }
}

/// An arrow along the probe's +z axis ending at the skin contact. Foxglove arrows point along
/// their +x axis, so the probe orientation is composed with a -90 degree turn about y
/// (which takes +x to +z).
fn probe_arrow(
    contact: Vec3,
    orientation: &same_schemas::Quaternion,
    length: f64,
    color: Color,
) -> ArrowPrimitive {
    let q = quaternion(orientation);
    let half = std::f64::consts::FRAC_1_SQRT_2;
    let turn = Quaternion {
        x: 0.0,
        y: -half,
        z: 0.0,
        w: half,
    };
    let axis = rotate(&q, [0.0, 0.0, 1.0]);
    let tail = sub(contact, scale(axis, length));
    let head_length = 0.25 * length;
    ArrowPrimitive {
        pose: Pose {
            position: vector(tail),
            orientation: multiply(&q, &turn),
        },
        shaft_length: length - head_length,
        shaft_diameter: 0.05 * length,
        head_length,
        head_diameter: 0.12 * length,
        color,
    }
}

fn vector(v: Vec3) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn quaternion(q: &same_schemas::Quaternion) -> Quaternion {
    Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

fn multiply(a: &Quaternion, b: &Quaternion) -> Quaternion {
    Quaternion {
        w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
        x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
    }
}

fn rotate(q: &Quaternion, v: Vec3) -> Vec3 {
    let u = [q.x, q.y, q.z];
    let t = scale(cross(u, v), 2.0);
    add(add(v, scale(t, q.w)), cross(u, t))
}

/// Shepperd's method; `m` is a rotation with columns the rotated axes.
fn matrix_to_quaternion(m: [[f64; 3]; 3]) -> Quaternion {
    let trace = m[0][0] + m[1][1] + m[2][2];
    if trace > 0.0 {
        let s = 2.0 * (trace + 1.0).sqrt();
        Quaternion {
            w: 0.25 * s,
            x: (m[2][1] - m[1][2]) / s,
            y: (m[0][2] - m[2][0]) / s,
            z: (m[1][0] - m[0][1]) / s,
        }
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        Quaternion {
            w: (m[2][1] - m[1][2]) / s,
            x: 0.25 * s,
            y: (m[0][1] + m[1][0]) / s,
            z: (m[0][2] + m[2][0]) / s,
        }
    } else if m[1][1] > m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt();
        Quaternion {
            w: (m[0][2] - m[2][0]) / s,
            x: (m[0][1] + m[1][0]) / s,
            y: 0.25 * s,
            z: (m[1][2] + m[2][1]) / s,
        }
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt();
        Quaternion {
            w: (m[1][0] - m[0][1]) / s,
            x: (m[0][2] + m[2][0]) / s,
            y: (m[1][2] + m[2][1]) / s,
            z: 0.25 * s,
        }
    }
}

fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: Vec3, k: f64) -> Vec3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: Vec3) -> Vec3 {
    let n = dot(a, a).sqrt();
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        [1.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use same_schemas::Frame;

    fn close(a: Vec3, b: Vec3) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9)
    }

    #[test]
    fn arrow_tip_touches_the_contact_along_the_probe_axis() {
        // Probe axis +z of the probe frame turned to world -y by a +90 degree turn about x.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = same_schemas::Quaternion {
            x: h,
            y: 0.0,
            z: 0.0,
            w: h,
        };
        let a = probe_arrow([0.1, 0.2, 0.3], &q, 0.08, BEST_PROBE);
        let o = a.pose.orientation;
        let along = rotate(&o, [1.0, 0.0, 0.0]);
        assert!(close(along, [0.0, -1.0, 0.0]), "{along:?}");
        let p = a.pose.position;
        let tip = add(
            [p.x, p.y, p.z],
            scale(along, a.shaft_length + a.head_length),
        );
        assert!(close(tip, [0.1, 0.2, 0.3]), "{tip:?}");
    }

    #[test]
    fn search_region_lies_in_the_skin_tangent_plane() {
        let region = SearchRegion {
            center: [0.0, 0.0, 0.1],
            normal: [0.0, 0.0, 1.0],
            major_axis: [0.0, 1.0, 0.0],
            semi_axes_m: [0.03, 0.01],
            confidence: 0.95,
            covariance: [[0.0; 3]; 3],
            population_covariance: [[0.0; 3]; 3],
        };
        let s = search_region(&region, 0.002);
        let q = s.pose.orientation;
        assert!(close(rotate(&q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        assert!(close(rotate(&q, [0.0, 0.0, 1.0]), [0.0, 0.0, 1.0]));
        assert_eq!((s.size.x, s.size.y, s.size.z), (0.06, 0.02, 0.002));
    }

    #[test]
    fn decimation_caps_triangles_and_compacts_vertices() {
        let n = 100u32;
        let mesh = Mesh {
            frame: Frame::World,
            vertices: (0..n + 2).map(|i| [i as f32, 0.0, 0.0]).collect(),
            triangles: (0..n).map(|i| [i, i + 1, i + 2]).collect(),
            normals: None,
        };
        let t = triangles(&mesh, 30, SKIN);
        assert_eq!(t.indices.len() / 3, 25); // every 4th triangle
        assert!(t.indices.iter().all(|&i| (i as usize) < t.points.len()));
        assert_eq!(t.points[0].x, 0.0);
        assert_eq!(triangles(&mesh, 1000, SKIN).indices.len(), 300);
    }

    #[test]
    fn organ_colours_are_distinct_and_stable() {
        let keys: Vec<OrganKey> = organs()
            .iter()
            .filter_map(|o| OrganKey::new(o.key))
            .take(12)
            .collect();
        let colors: Vec<Color> = keys.iter().map(|k| organ_color(*k)).collect();
        for (i, a) in colors.iter().enumerate() {
            for b in &colors[i + 1..] {
                assert!(a != b);
            }
            assert!([a.r, a.g, a.b].iter().all(|c| (0.0..=1.0).contains(c)));
        }
        assert_eq!(organ_color(keys[0]), colors[0]);
    }
}
