//! Foxglove well-known schemas (JSON schema encoding) and JSON encoders for
//! them, so that Foxglove Studio / Lichtblick 3D panels show the rover.
//!
//! Field names and nesting follow the `foxglove.*` schemas of the Foxglove
//! SDK (`schemas/jsonschema/*.json`); the viewers recognise a channel by its
//! schema name, and parse the JSON message by those field names. Optional
//! fields of newer schema revisions (`message_id`, `lineage`) are omitted.

use serde_json::{json, Value};

/// Schema name of a timestamped pose in a frame.
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
/// Schema name of a transform between two frames.
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
/// Schema name of a 3D scene update (entities with primitives).
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

/// A Foxglove `time`: seconds and nanoseconds since an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, 0..=999 999 999.
    pub nsec: u32,
}

impl Timestamp {
    /// Splits a time in ns.
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }

    fn to_json(self) -> Value {
        json!({"sec": self.sec, "nsec": self.nsec})
    }
}

/// A pose: position (m) and orientation as a unit quaternion (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3 {
    /// Position x, y, z, m.
    pub position: [f64; 3],
    /// Orientation quaternion x, y, z, w.
    pub orientation: [f64; 4],
}

impl Pose3 {
    /// A planar pose (x, y, yaw θ) at height `z`: rotation about the z axis,
    /// q = (0, 0, sin θ/2, cos θ/2).
    pub fn planar(x: f64, y: f64, z: f64, theta: f64) -> Self {
        let half = 0.5 * theta;
        Self {
            position: [x, y, z],
            orientation: [0.0, 0.0, half.sin(), half.cos()],
        }
    }

    fn to_json(self) -> Value {
        json!({
            "position": vector3_json(self.position),
            "orientation": quaternion_json(self.orientation),
        })
    }
}

/// An RGBA colour, components in 0..=1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha (1 = opaque).
    pub a: f64,
}

fn vector3_json(v: [f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

fn quaternion_json(q: [f64; 4]) -> Value {
    json!({"x": q[0], "y": q[1], "z": q[2], "w": q[3]})
}

// ---- schema building blocks (JSON schema text of the foxglove types) ----

fn time_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "description": description,
    })
}

fn duration_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "description": description,
    })
}

fn number(description: &str) -> Value {
    json!({"type": "number", "description": description})
}

fn string(description: &str) -> Value {
    json!({"type": "string", "description": description})
}

fn vector3_schema(description: &str) -> Value {
    json!({
        "title": "foxglove.Vector3",
        "description": description,
        "type": "object",
        "properties": {
            "x": number("x coordinate length"),
            "y": number("y coordinate length"),
            "z": number("z coordinate length"),
        },
        "required": ["x", "y", "z"],
    })
}

fn quaternion_schema(description: &str) -> Value {
    json!({
        "title": "foxglove.Quaternion",
        "description": description,
        "type": "object",
        "properties": {
            "x": number("x value"),
            "y": number("y value"),
            "z": number("z value"),
            "w": number("w value"),
        },
        "required": ["x", "y", "z", "w"],
    })
}

fn pose_schema(description: &str) -> Value {
    json!({
        "title": "foxglove.Pose",
        "description": description,
        "type": "object",
        "properties": {
            "position": vector3_schema("Point denoting position in 3D space"),
            "orientation": quaternion_schema("Quaternion denoting orientation in 3D space"),
        },
        "required": ["position", "orientation"],
    })
}

fn color_schema(description: &str) -> Value {
    json!({
        "title": "foxglove.Color",
        "description": description,
        "type": "object",
        "properties": {
            "r": number("Red value between 0 and 1"),
            "g": number("Green value between 0 and 1"),
            "b": number("Blue value between 0 and 1"),
            "a": number("Alpha value between 0 and 1"),
        },
        "required": ["r", "g", "b", "a"],
    })
}

/// JSON schema of `foxglove.PoseInFrame`.
pub fn pose_in_frame_schema() -> String {
    json!({
        "title": POSE_IN_FRAME,
        "description": "A timestamped pose for an object or reference frame in 3D space",
        "type": "object",
        "properties": {
            "timestamp": time_schema("Timestamp of pose"),
            "frame_id": string("Frame of reference for pose position and orientation"),
            "pose": pose_schema("Pose in 3D space"),
        },
        "required": ["timestamp", "frame_id", "pose"],
    })
    .to_string()
}

/// JSON schema of `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> String {
    json!({
        "title": FRAME_TRANSFORM,
        "description": "A transform between two reference frames in 3D space",
        "type": "object",
        "properties": {
            "timestamp": time_schema("Timestamp of transform"),
            "parent_frame_id": string("Name of the parent frame"),
            "child_frame_id": string("Name of the child frame"),
            "translation": vector3_schema("Translation component of the transform"),
            "rotation": quaternion_schema("Rotation component of the transform"),
        },
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
    })
    .to_string()
}

/// JSON schema of `foxglove.SceneUpdate`, with the cube and arrow primitives
/// spelled out; the other primitive arrays (which etna leaves empty) are
/// declared as arrays of objects.
pub fn scene_update_schema() -> String {
    let any_objects = |description: &str| json!({"type": "array", "items": {"type": "object"}, "description": description});
    let cube = json!({
        "title": "foxglove.CubePrimitive",
        "description": "A primitive representing a cube or rectangular prism",
        "type": "object",
        "properties": {
            "pose": pose_schema("Position of the center of the cube and orientation of the cube"),
            "size": vector3_schema("Size of the cube along each axis"),
            "color": color_schema("Color of the cube"),
        },
        "required": ["pose", "size", "color"],
    });
    let arrow = json!({
        "title": "foxglove.ArrowPrimitive",
        "description": "A primitive representing an arrow",
        "type": "object",
        "properties": {
            "pose": pose_schema("Position of the arrow's tail and orientation of the arrow"),
            "shaft_length": number("Length of the arrow shaft"),
            "shaft_diameter": number("Diameter of the arrow shaft"),
            "head_length": number("Length of the arrow head"),
            "head_diameter": number("Diameter of the arrow head"),
            "color": color_schema("Color of the arrow"),
        },
        "required": ["pose", "shaft_length", "shaft_diameter", "head_length", "head_diameter", "color"],
    });
    let entity = json!({
        "title": "foxglove.SceneEntity",
        "description": "A visual element in a 3D scene",
        "type": "object",
        "properties": {
            "timestamp": time_schema("Timestamp of the entity"),
            "frame_id": string("Frame of reference"),
            "id": string("Identifier for the entity"),
            "lifetime": duration_schema("Time after which the entity is removed; zero: never"),
            "frame_locked": {"type": "boolean", "description": "Whether the entity follows frame_id"},
            "metadata": {
                "type": "array",
                "items": {
                    "title": "foxglove.KeyValuePair",
                    "type": "object",
                    "properties": {"key": string("Key"), "value": string("Value")},
                    "required": ["key", "value"],
                },
                "description": "Additional user-provided metadata",
            },
            "arrows": {"type": "array", "items": arrow, "description": "Arrow primitives"},
            "cubes": {"type": "array", "items": cube, "description": "Cube primitives"},
            "spheres": any_objects("Sphere primitives"),
            "cylinders": any_objects("Cylinder primitives"),
            "lines": any_objects("Line primitives"),
            "triangles": any_objects("Triangle list primitives"),
            "texts": any_objects("Text primitives"),
            "models": any_objects("Model primitives"),
        },
        "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
            "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"],
    });
    let deletion = json!({
        "title": "foxglove.SceneEntityDeletion",
        "description": "Command to remove previously published entities",
        "type": "object",
        "properties": {
            "timestamp": time_schema("Only matching entities earlier than this are deleted"),
            "type": {
                "title": "foxglove.SceneEntityDeletionType",
                "oneOf": [
                    {"title": "MATCHING_ID", "const": 0},
                    {"title": "ALL", "const": 1},
                ],
            },
            "id": string("Identifier which must match if type is MATCHING_ID"),
        },
        "required": ["timestamp", "type", "id"],
    });
    json!({
        "title": SCENE_UPDATE,
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": deletion, "description": "Scene entities to delete"},
            "entities": {"type": "array", "items": entity, "description": "Scene entities to add or replace"},
        },
        "required": ["deletions", "entities"],
    })
    .to_string()
}

/// A `foxglove.PoseInFrame` message as JSON.
pub fn pose_in_frame_json(stamp: Timestamp, frame_id: &str, pose: Pose3) -> String {
    json!({
        "timestamp": stamp.to_json(),
        "frame_id": frame_id,
        "pose": pose.to_json(),
    })
    .to_string()
}

/// A `foxglove.FrameTransform` message as JSON: `child` posed in `parent`.
pub fn frame_transform_json(stamp: Timestamp, parent: &str, child: &str, pose: Pose3) -> String {
    json!({
        "timestamp": stamp.to_json(),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": vector3_json(pose.position),
        "rotation": quaternion_json(pose.orientation),
    })
    .to_string()
}

/// A `foxglove.SceneUpdate` replacing entity `id` by one box of `size` (m)
/// at `pose` in `frame_id`, following that frame (e.g. the rover body on
/// `base_link`).
pub fn scene_update_box_json(
    stamp: Timestamp,
    frame_id: &str,
    id: &str,
    pose: Pose3,
    size: [f64; 3],
    color: Color,
) -> String {
    json!({
        "deletions": [],
        "entities": [{
            "timestamp": stamp.to_json(),
            "frame_id": frame_id,
            "id": id,
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": true,
            "metadata": [],
            "arrows": [],
            "cubes": [{
                "pose": pose.to_json(),
                "size": vector3_json(size),
                "color": {"r": color.r, "g": color.g, "b": color.b, "a": color.a},
            }],
            "spheres": [],
            "cylinders": [],
            "lines": [],
            "triangles": [],
            "texts": [],
            "models": [],
        }],
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key a schema marks `required` is present in the message, recursively.
    fn assert_has_required(schema: &Value, message: &Value, at: &str) {
        if let Some(required) = schema.get("required").and_then(Value::as_array) {
            for key in required {
                let key = key.as_str().unwrap();
                assert!(
                    message.get(key).is_some(),
                    "{at}.{key} missing in {message}"
                );
            }
        }
        if let (Some(props), Some(obj)) = (
            schema.get("properties").and_then(Value::as_object),
            message.as_object(),
        ) {
            for (key, sub) in props {
                if let Some(value) = obj.get(key) {
                    assert_has_required(sub, value, &format!("{at}.{key}"));
                    if let (Some(items), Some(array)) = (sub.get("items"), value.as_array()) {
                        for v in array {
                            assert_has_required(items, v, &format!("{at}.{key}[]"));
                        }
                    }
                }
            }
        }
    }

    fn parse(text: &str) -> Value {
        serde_json::from_str(text).unwrap()
    }

    #[test]
    fn planar_pose_is_a_unit_yaw_quaternion() {
        let p = Pose3::planar(1.0, 2.0, 0.3, std::f64::consts::FRAC_PI_2);
        let [x, y, z, w] = p.orientation;
        assert_eq!((x, y), (0.0, 0.0));
        assert!((z - 0.5f64.sqrt()).abs() < 1e-15 && (w - 0.5f64.sqrt()).abs() < 1e-15);
        // Yaw recovered from the quaternion: atan2(2wz, 1 − 2z²).
        let yaw = (2.0 * w * z).atan2(1.0 - 2.0 * z * z);
        assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn timestamp_splits_ns() {
        assert_eq!(
            Timestamp::from_ns(12_345_678_901),
            Timestamp {
                sec: 12,
                nsec: 345_678_901
            }
        );
    }

    #[test]
    fn pose_in_frame_uses_foxglove_field_names() {
        let stamp = Timestamp::from_ns(3_000_000_007);
        let msg = parse(&pose_in_frame_json(
            stamp,
            "world",
            Pose3::planar(1.5, -2.0, 0.0, 0.0),
        ));
        assert_eq!(msg["timestamp"]["sec"], 3);
        assert_eq!(msg["timestamp"]["nsec"], 7);
        assert_eq!(msg["frame_id"], "world");
        assert_eq!(msg["pose"]["position"]["x"], 1.5);
        assert_eq!(msg["pose"]["position"]["y"], -2.0);
        assert_eq!(msg["pose"]["orientation"]["w"], 1.0);
        let schema = parse(&pose_in_frame_schema());
        assert_eq!(schema["title"], POSE_IN_FRAME);
        assert_has_required(&schema, &msg, "PoseInFrame");
    }

    #[test]
    fn frame_transform_uses_foxglove_field_names() {
        let msg = parse(&frame_transform_json(
            Timestamp::from_ns(1),
            "world",
            "base_link",
            Pose3::planar(0.5, 0.25, 0.1, 1.0),
        ));
        assert_eq!(msg["parent_frame_id"], "world");
        assert_eq!(msg["child_frame_id"], "base_link");
        assert_eq!(msg["translation"]["z"], 0.1);
        assert_eq!(msg["rotation"]["z"], 0.5f64.sin());
        let schema = parse(&frame_transform_schema());
        assert_eq!(schema["title"], FRAME_TRANSFORM);
        assert_has_required(&schema, &msg, "FrameTransform");
    }

    #[test]
    fn scene_update_box_satisfies_its_schema() {
        let msg = parse(&scene_update_box_json(
            Timestamp::from_ns(0),
            "base_link",
            "rover",
            Pose3::planar(0.0, 0.0, 0.2, 0.0),
            [0.8, 0.6, 0.25],
            Color {
                r: 0.8,
                g: 0.8,
                b: 0.8,
                a: 1.0,
            },
        ));
        assert_eq!(msg["entities"][0]["cubes"][0]["size"]["x"], 0.8);
        assert_eq!(msg["entities"][0]["frame_locked"], true);
        let schema = parse(&scene_update_schema());
        assert_eq!(schema["title"], SCENE_UPDATE);
        assert_has_required(&schema, &msg, "SceneUpdate");
    }

    #[test]
    fn frame_names_are_json_escaped() {
        let msg = parse(&pose_in_frame_json(
            Timestamp::from_ns(0),
            "we\"ird",
            Pose3::planar(0.0, 0.0, 0.0, 0.0),
        ));
        assert_eq!(msg["frame_id"], "we\"ird");
    }
}
