//! The Foxglove message types SAMe writes for visualisation, `foxglove.SceneUpdate` and
//! `foxglove.FrameTransform`, as serde structs with the field names of Foxglove's published
//! JSON schemas, and those schemas (`jsonschema` encoding) so that Foxglove and Lichtblick
//! recognise the channels with no plugin.
//!
//! Units follow Foxglove: metres, colours as RGBA in `[0, 1]`, times as `{sec, nsec}`.
//! Enumerations are written as their integer values.

use serde::Serialize;
use serde_json::{Map, Value, json};

use same_schemas::Bytes;

/// A Foxglove message type: its schema name and JSON Schema.
pub trait FoxgloveSchema: Serialize {
    /// The schema name, for example `foxglove.SceneUpdate`.
    const NAME: &'static str;
    /// The JSON Schema of the message.
    fn schema() -> Value;
    /// The JSON Schema, pretty-printed.
    fn schema_text() -> String {
        let mut s = serde_json::to_string_pretty(&Self::schema()).unwrap_or_default();
        s.push('\n');
        s
    }
}

/// A timestamp: seconds and nanoseconds since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    /// The time of `ns` nanoseconds since the Unix epoch (saturating at `u32::MAX` seconds).
    pub fn from_ns(ns: u64) -> Self {
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        // The remainder is below 1e9 and fits a u32.
        let nsec = u32::try_from(ns % 1_000_000_000).unwrap_or(0);
        Self { sec, nsec }
    }
}

/// A signed duration: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

/// A vector, metres where it is a length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A point, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A rotation, `(x, y, z, w)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// A position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

/// An RGBA colour, each channel in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// A key and a value.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// An arrow: its tail at `pose.position`, pointing along the pose's +x axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    /// Length of the shaft, metres.
    pub shaft_length: f64,
    /// Diameter of the shaft, metres.
    pub shaft_diameter: f64,
    /// Length of the head, metres.
    pub head_length: f64,
    /// Diameter of the head, metres.
    pub head_diameter: f64,
    pub color: Color,
}

/// A box, `size` metres along its axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// An ellipsoid with diameters `size`, metres, along its axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpherePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// A cylinder or cone along its +z axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    /// Bottom radius as a fraction of `size`.
    pub bottom_scale: f64,
    /// Top radius as a fraction of `size`.
    pub top_scale: f64,
    pub color: Color,
}

/// How a line primitive joins its points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineType {
    /// 0-1, 1-2, ..., (n-2)-(n-1).
    LineStrip,
    /// A strip closed back to the first point.
    LineLoop,
    /// 0-1, 2-3, 4-5, ...
    LineList,
}

impl Serialize for LineType {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(match self {
            LineType::LineStrip => 0,
            LineType::LineLoop => 1,
            LineType::LineList => 2,
        })
    }
}

/// Lines through points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub line_type: LineType,
    pub pose: Pose,
    /// Width of the line, metres (pixels when `scale_invariant`).
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point3>,
    pub color: Color,
    /// Per-point colours; empty to use `color`.
    pub colors: Vec<Color>,
    /// Indices into `points`; empty to use the points in order.
    pub indices: Vec<u32>,
}

/// Triangles: `points` taken three at a time, or through `indices` when non-empty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TriangleListPrimitive {
    pub pose: Pose,
    pub points: Vec<Point3>,
    pub color: Color,
    /// Per-point colours; empty to use `color`.
    pub colors: Vec<Color>,
    /// Indices into `points`, three per triangle; empty to use the points in order.
    pub indices: Vec<u32>,
}

/// A text label.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    /// Whether the text always faces the camera.
    pub billboard: bool,
    /// Font size, metres (pixels when `scale_invariant`).
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// A 3D model, by URL or inline data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelPrimitive {
    pub pose: Pose,
    pub scale: Vector3,
    pub color: Color,
    pub override_color: bool,
    pub url: String,
    pub media_type: String,
    /// Inline model bytes, base64 in JSON.
    pub data: Bytes,
}

/// One visual entity: primitives in one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// How long the entity stays visible; zero for ever.
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<TriangleListPrimitive>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<ModelPrimitive>,
}

impl SceneEntity {
    /// An empty entity.
    pub fn new(timestamp: Time, frame_id: &str, id: String) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.to_owned(),
            id,
            lifetime: Duration::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// Which entities a deletion removes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeletionType {
    /// The entity with the deletion's `id`.
    MatchingId,
    /// Every entity.
    All,
}

impl Serialize for DeletionType {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(match self {
            DeletionType::MatchingId => 0,
            DeletionType::All => 1,
        })
    }
}

/// Removes entities published before `timestamp`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub deletion_type: DeletionType,
    pub id: String,
}

/// `foxglove.SceneUpdate`: deletions, then new or replaced entities.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.FrameTransform`: the pose of `child_frame_id` in `parent_frame_id`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    /// Translation of the child's origin in the parent, metres.
    pub translation: Vector3,
    pub rotation: Quaternion,
}

impl FoxgloveSchema for SceneUpdate {
    const NAME: &'static str = "foxglove.SceneUpdate";
    fn schema() -> Value {
        schema::scene_update()
    }
}

impl FoxgloveSchema for FrameTransform {
    const NAME: &'static str = "foxglove.FrameTransform";
    fn schema() -> Value {
        schema::frame_transform()
    }
}

/// The JSON Schemas, built from the same pieces as Foxglove's (inlined, no `$ref`).
mod schema {
    use super::*;

    fn object(title: &str, description: &str, properties: &[(&str, Value)]) -> Value {
        let props: Map<String, Value> = properties
            .iter()
            .map(|(k, v)| ((*k).to_owned(), v.clone()))
            .collect();
        json!({ "title": title, "description": description, "type": "object", "properties": props })
    }

    fn typed(ty: &str, description: &str) -> Value {
        json!({ "type": ty, "description": description })
    }

    fn array(items: Value, description: &str) -> Value {
        json!({ "type": "array", "items": items, "description": description })
    }

    fn time(description: &str) -> Value {
        json!({
            "type": "object", "title": "time", "description": description,
            "properties": {
                "sec": { "type": "integer", "minimum": 0 },
                "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
            }
        })
    }

    fn duration(description: &str) -> Value {
        json!({
            "type": "object", "title": "duration", "description": description,
            "properties": {
                "sec": { "type": "integer" },
                "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
            }
        })
    }

    fn xyz(title: &str, description: &str) -> Value {
        object(
            title,
            description,
            &[
                ("x", typed("number", "x coordinate")),
                ("y", typed("number", "y coordinate")),
                ("z", typed("number", "z coordinate")),
            ],
        )
    }

    fn quaternion(description: &str) -> Value {
        object(
            "foxglove.Quaternion",
            description,
            &[
                ("x", typed("number", "x value")),
                ("y", typed("number", "y value")),
                ("z", typed("number", "z value")),
                ("w", typed("number", "w value")),
            ],
        )
    }

    fn pose(description: &str) -> Value {
        object(
            "foxglove.Pose",
            description,
            &[
                (
                    "position",
                    xyz("foxglove.Vector3", "Point denoting position in 3D space"),
                ),
                (
                    "orientation",
                    quaternion("Quaternion denoting orientation in 3D space"),
                ),
            ],
        )
    }

    fn color(description: &str) -> Value {
        object(
            "foxglove.Color",
            description,
            &[
                ("r", typed("number", "Red value between 0 and 1")),
                ("g", typed("number", "Green value between 0 and 1")),
                ("b", typed("number", "Blue value between 0 and 1")),
                ("a", typed("number", "Alpha value between 0 and 1")),
            ],
        )
    }

    fn enumeration(title: &str, description: &str, values: &[(&str, u8, &str)]) -> Value {
        let one_of: Vec<Value> = values
            .iter()
            .map(
                |(name, value, desc)| json!({ "title": name, "const": value, "description": desc }),
            )
            .collect();
        json!({ "title": title, "description": description, "oneOf": one_of })
    }

    fn points(description: &str) -> Value {
        array(
            xyz(
                "foxglove.Point3",
                "A point representing a position in 3D space",
            ),
            description,
        )
    }

    fn colors(description: &str) -> Value {
        array(color("A color in RGBA format"), description)
    }

    fn indices(description: &str) -> Value {
        array(json!({ "type": "integer", "minimum": 0 }), description)
    }

    fn scene_entity() -> Value {
        let arrow = object(
            "foxglove.ArrowPrimitive",
            "A primitive representing an arrow",
            &[
                (
                    "pose",
                    pose(
                        "Position of the arrow's tail and orientation of the arrow. Identity orientation means the arrow points in the +x direction.",
                    ),
                ),
                ("shaft_length", typed("number", "Length of the arrow shaft")),
                (
                    "shaft_diameter",
                    typed("number", "Diameter of the arrow shaft"),
                ),
                ("head_length", typed("number", "Length of the arrow head")),
                (
                    "head_diameter",
                    typed("number", "Diameter of the arrow head"),
                ),
                ("color", color("Color of the arrow")),
            ],
        );
        let cube = object(
            "foxglove.CubePrimitive",
            "A primitive representing a cube or rectangular prism",
            &[
                (
                    "pose",
                    pose("Position of the center of the cube and orientation of the cube"),
                ),
                (
                    "size",
                    xyz("foxglove.Vector3", "Size of the cube along each axis"),
                ),
                ("color", color("Color of the cube")),
            ],
        );
        let sphere = object(
            "foxglove.SpherePrimitive",
            "A primitive representing a sphere or ellipsoid",
            &[
                (
                    "pose",
                    pose("Position of the center of the sphere and orientation of the sphere"),
                ),
                (
                    "size",
                    xyz(
                        "foxglove.Vector3",
                        "Size (diameter) of the sphere along each axis",
                    ),
                ),
                ("color", color("Color of the sphere")),
            ],
        );
        let cylinder = object(
            "foxglove.CylinderPrimitive",
            "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
            &[
                (
                    "pose",
                    pose(
                        "Position of the center of the cylinder and orientation of the cylinder. The flat face(s) are perpendicular to the z-axis.",
                    ),
                ),
                (
                    "size",
                    xyz("foxglove.Vector3", "Size of the cylinder's bounding box"),
                ),
                (
                    "bottom_scale",
                    typed(
                        "number",
                        "0-1, ratio of the diameter of the cylinder's bottom face (min z) to the bottom of the bounding box",
                    ),
                ),
                (
                    "top_scale",
                    typed(
                        "number",
                        "0-1, ratio of the diameter of the cylinder's top face (max z) to the top of the bounding box",
                    ),
                ),
                ("color", color("Color of the cylinder")),
            ],
        );
        let line = object(
            "foxglove.LinePrimitive",
            "A primitive representing a series of points connected by lines",
            &[
                (
                    "type",
                    enumeration(
                        "foxglove.LineType",
                        "Drawing primitive to use for lines",
                        &[
                            (
                                "LINE_STRIP",
                                0,
                                "Connected line segments: 0-1, 1-2, ..., (n-1)-n",
                            ),
                            (
                                "LINE_LOOP",
                                1,
                                "Closed polygon: 0-1, 1-2, ..., (n-1)-n, n-0",
                            ),
                            (
                                "LINE_LIST",
                                2,
                                "Individual line segments: 0-1, 2-3, 4-5, ...",
                            ),
                        ],
                    ),
                ),
                ("pose", pose("Origin of lines relative to reference frame")),
                (
                    "thickness",
                    json!({ "type": "number", "minimum": 0, "description": "Line thickness" }),
                ),
                (
                    "scale_invariant",
                    typed(
                        "boolean",
                        "Indicates whether `thickness` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)",
                    ),
                ),
                ("points", points("Points along the line")),
                (
                    "color",
                    color(
                        "Solid color to use for the whole line. One of `color` or `colors` must be provided.",
                    ),
                ),
                (
                    "colors",
                    colors(
                        "Per-point colors (if specified, must have the same length as `points`). One of `color` or `colors` must be provided.",
                    ),
                ),
                (
                    "indices",
                    indices(
                        "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data.",
                    ),
                ),
            ],
        );
        let triangles = object(
            "foxglove.TriangleListPrimitive",
            "A primitive representing a set of triangles or a surface tiled by triangles",
            &[
                (
                    "pose",
                    pose("Origin of triangles relative to reference frame"),
                ),
                (
                    "points",
                    points(
                        "Vertices to use for triangles, interpreted as a list of triples (0-1-2, 3-4-5, ...)",
                    ),
                ),
                (
                    "color",
                    color(
                        "Solid color to use for the whole shape. One of `color` or `colors` must be provided.",
                    ),
                ),
                (
                    "colors",
                    colors(
                        "Per-vertex colors (if specified, must have the same length as `points`). One of `color` or `colors` must be provided.",
                    ),
                ),
                (
                    "indices",
                    indices(
                        "Indices into the `points` and `colors` attribute arrays, which can be used to avoid duplicating attribute data.",
                    ),
                ),
            ],
        );
        let text = object(
            "foxglove.TextPrimitive",
            "A primitive representing a text label",
            &[
                (
                    "pose",
                    pose(
                        "Position of the center of the text box and orientation of the text. Identity orientation means the text is oriented in the xy-plane and flows from -x to +x.",
                    ),
                ),
                (
                    "billboard",
                    typed(
                        "boolean",
                        "Whether the text should respect `pose.orientation` (false) or always face the camera (true)",
                    ),
                ),
                (
                    "font_size",
                    typed("number", "Font size (height of one line of text)"),
                ),
                (
                    "scale_invariant",
                    typed(
                        "boolean",
                        "Indicates whether `font_size` is a fixed size in screen pixels (true), or specified in world coordinates and scales with distance from the camera (false)",
                    ),
                ),
                ("color", color("Color of the text")),
                ("text", typed("string", "Text")),
            ],
        );
        let model = object(
            "foxglove.ModelPrimitive",
            "A primitive representing a 3D model file loaded from an external URL or embedded data",
            &[
                ("pose", pose("Origin of model relative to reference frame")),
                (
                    "scale",
                    xyz(
                        "foxglove.Vector3",
                        "Scale factor to apply to the model along each axis",
                    ),
                ),
                (
                    "color",
                    color("Solid color to use for the whole model if `override_color` is true."),
                ),
                (
                    "override_color",
                    typed(
                        "boolean",
                        "Whether to use the color specified in `color` instead of any materials embedded in the original model.",
                    ),
                ),
                (
                    "url",
                    typed(
                        "string",
                        "URL pointing to model file. One of `url` or `data` should be provided.",
                    ),
                ),
                (
                    "media_type",
                    typed(
                        "string",
                        "[Media type](https://developer.mozilla.org/en-US/docs/Web/HTTP/Basics_of_HTTP/MIME_types) of embedded model (e.g. `model/gltf-binary`). Required if `data` is provided instead of `url`. Overrides the inferred media type if `url` is provided.",
                    ),
                ),
                (
                    "data",
                    json!({ "type": "string", "contentEncoding": "base64", "description": "Embedded model. One of `url` or `data` should be provided. If `data` is provided, `media_type` must be set to indicate the type of the data." }),
                ),
            ],
        );
        let key_value = object(
            "foxglove.KeyValuePair",
            "A key with its associated value",
            &[
                ("key", typed("string", "Key")),
                ("value", typed("string", "Value")),
            ],
        );
        object(
            "foxglove.SceneEntity",
            "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same frame of reference.",
            &[
                ("timestamp", time("Timestamp of the entity")),
                ("frame_id", typed("string", "Frame of reference")),
                (
                    "id",
                    typed(
                        "string",
                        "Identifier for the entity. A entity will replace any prior entity on the same topic with the same `id`.",
                    ),
                ),
                (
                    "lifetime",
                    duration(
                        "Length of time (relative to `timestamp`) after which the entity should be automatically removed. Zero value indicates the entity should remain visible until it is replaced or deleted.",
                    ),
                ),
                (
                    "frame_locked",
                    typed(
                        "boolean",
                        "Whether the entity should keep its location in the fixed frame (false) or follow the frame specified in `frame_id` as it moves relative to the fixed frame (true)",
                    ),
                ),
                (
                    "metadata",
                    array(
                        key_value,
                        "Additional user-provided metadata associated with the entity. Keys must be unique.",
                    ),
                ),
                ("arrows", array(arrow, "Arrow primitives")),
                ("cubes", array(cube, "Cube primitives")),
                ("spheres", array(sphere, "Sphere primitives")),
                ("cylinders", array(cylinder, "Cylinder primitives")),
                ("lines", array(line, "Line primitives")),
                ("triangles", array(triangles, "Triangle list primitives")),
                ("texts", array(text, "Text primitives")),
                ("models", array(model, "Model primitives")),
            ],
        )
    }

    pub(super) fn scene_update() -> Value {
        let deletion = object(
            "foxglove.SceneEntityDeletion",
            "Command to remove previously published entities",
            &[
                (
                    "timestamp",
                    time(
                        "Timestamp of the deletion. Only matching entities earlier than this timestamp will be deleted.",
                    ),
                ),
                (
                    "type",
                    enumeration(
                        "foxglove.SceneEntityDeletionType",
                        "Type of deletion action to perform",
                        &[
                            (
                                "MATCHING_ID",
                                0,
                                "Delete the existing entity on the same topic that has the provided `id`",
                            ),
                            ("ALL", 1, "Delete all existing entities on the same topic"),
                        ],
                    ),
                ),
                (
                    "id",
                    typed(
                        "string",
                        "Identifier which must match if `type` is `MATCHING_ID`.",
                    ),
                ),
            ],
        );
        let mut schema = object(
            "foxglove.SceneUpdate",
            "An update to the entities displayed in a 3D scene",
            &[
                ("deletions", array(deletion, "Scene entities to delete")),
                (
                    "entities",
                    array(scene_entity(), "Scene entities to add or replace"),
                ),
            ],
        );
        schema["$comment"] = json!("Generated by same-recordings to match foxglove.SceneUpdate");
        schema
    }

    pub(super) fn frame_transform() -> Value {
        let mut schema = object(
            "foxglove.FrameTransform",
            "A transform between two reference frames in 3D space",
            &[
                ("timestamp", time("Timestamp of transform")),
                (
                    "parent_frame_id",
                    typed("string", "Name of the parent frame"),
                ),
                ("child_frame_id", typed("string", "Name of the child frame")),
                (
                    "translation",
                    xyz("foxglove.Vector3", "Translation component of the transform"),
                ),
                (
                    "rotation",
                    quaternion("Rotation component of the transform"),
                ),
            ],
        );
        schema["$comment"] = json!("Generated by same-recordings to match foxglove.FrameTransform");
        schema
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field a struct serializes is declared in its schema, recursively.
    fn assert_covered(value: &Value, schema: &Value, path: &str) {
        match value {
            Value::Object(fields) => {
                let props = schema["properties"].as_object();
                assert!(props.is_some(), "{path}: schema has no properties");
                for (k, v) in fields {
                    let sub = props.and_then(|p| p.get(k));
                    assert!(sub.is_some(), "{path}.{k} is not in the schema");
                    if let Some(sub) = sub {
                        assert_covered(v, sub, &format!("{path}.{k}"));
                    }
                }
            }
            Value::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    assert_covered(item, &schema["items"], &format!("{path}[{i}]"));
                }
            }
            _ => {}
        }
    }

    #[test]
    fn serialized_fields_match_the_schemas() {
        let pose = Pose::default();
        let color = Color {
            r: 1.0,
            g: 0.5,
            b: 0.0,
            a: 1.0,
        };
        let mut entity = SceneEntity::new(Time::from_ns(1_500_000_000), "world", "e".into());
        entity.metadata.push(KeyValuePair {
            key: "k".into(),
            value: "v".into(),
        });
        entity.arrows.push(ArrowPrimitive {
            pose,
            shaft_length: 0.1,
            shaft_diameter: 0.01,
            head_length: 0.02,
            head_diameter: 0.02,
            color,
        });
        entity.cubes.push(CubePrimitive {
            pose,
            size: Vector3::default(),
            color,
        });
        entity.spheres.push(SpherePrimitive {
            pose,
            size: Vector3::default(),
            color,
        });
        entity.cylinders.push(CylinderPrimitive {
            pose,
            size: Vector3::default(),
            bottom_scale: 1.0,
            top_scale: 0.0,
            color,
        });
        entity.lines.push(LinePrimitive {
            line_type: LineType::LineLoop,
            pose,
            thickness: 1.0,
            scale_invariant: true,
            points: vec![Point3::default()],
            color,
            colors: vec![color],
            indices: vec![0],
        });
        entity.triangles.push(TriangleListPrimitive {
            pose,
            points: vec![Point3::default(); 3],
            color,
            colors: vec![],
            indices: vec![0, 1, 2],
        });
        entity.texts.push(TextPrimitive {
            pose,
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color,
            text: "liver".into(),
        });
        entity.models.push(ModelPrimitive {
            pose,
            scale: Vector3::default(),
            color,
            override_color: false,
            url: String::new(),
            media_type: "model/gltf-binary".into(),
            data: Bytes(vec![1, 2]),
        });
        let update = SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                timestamp: Time::default(),
                deletion_type: DeletionType::All,
                id: String::new(),
            }],
            entities: vec![entity],
        };
        let value = serde_json::to_value(&update).unwrap_or_default();
        assert_eq!(
            value["entities"][0]["timestamp"],
            json!({ "sec": 1, "nsec": 500_000_000 })
        );
        assert_eq!(value["entities"][0]["lines"][0]["type"], json!(1));
        assert_eq!(value["deletions"][0]["type"], json!(1));
        assert_covered(&value, &SceneUpdate::schema(), "SceneUpdate");

        let tf = FrameTransform {
            timestamp: Time::default(),
            parent_frame_id: "world".into(),
            child_frame_id: "body".into(),
            translation: Vector3::default(),
            rotation: Quaternion::default(),
        };
        assert_covered(
            &serde_json::to_value(&tf).unwrap_or_default(),
            &FrameTransform::schema(),
            "FrameTransform",
        );
    }

    #[test]
    fn time_splits_nanoseconds() {
        assert_eq!(Time::from_ns(12_000_000_007), Time { sec: 12, nsec: 7 });
        assert_eq!(Time::from_ns(u64::MAX).sec, u32::MAX);
    }
}
