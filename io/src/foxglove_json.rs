//! Foxglove's well-known message types in their JSON encoding (message encoding `json`, schema
//! encoding `jsonschema`, bytes as base64): the schemas the MCAP writer registers and the
//! messages it writes. Foxglove recognises the types by schema name (`foxglove.RawImage`, …);
//! the schemas describe exactly the fields written, and mark bytes with `contentEncoding:
//! base64` so that viewers decode them.

use base64::Engine;
use serde_json::{Value, json};
use sharpy_core::vec3::norm;
use sharpy_geometry::Intrinsics;

fn time_schema() -> Value {
    json!({"type": "object", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn xyz_schema(title: &str) -> Value {
    json!({"title": title, "type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn quat_schema() -> Value {
    json!({"title": "foxglove.Quaternion", "type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"},
        "w": {"type": "number"}}})
}

fn pose_schema() -> Value {
    json!({"title": "foxglove.Pose", "type": "object", "properties": {
        "position": xyz_schema("foxglove.Vector3"), "orientation": quat_schema()}})
}

fn color_schema() -> Value {
    json!({"title": "foxglove.Color", "type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"},
        "a": {"type": "number"}}})
}

fn object(title: &str, properties: Value) -> Value {
    json!({"title": title, "type": "object", "properties": properties})
}

/// JSON schema of foxglove.RawImage.
pub fn raw_image_schema() -> Value {
    object(
        "foxglove.RawImage",
        json!({
            "timestamp": time_schema(),
            "frame_id": {"type": "string"},
            "width": {"type": "integer", "minimum": 0},
            "height": {"type": "integer", "minimum": 0},
            "encoding": {"type": "string"},
            "step": {"type": "integer", "minimum": 0},
            "data": {"type": "string", "contentEncoding": "base64"}
        }),
    )
}

/// JSON schema of foxglove.CameraCalibration.
pub fn camera_calibration_schema() -> Value {
    let arr = |n: Option<usize>| match n {
        Some(n) => json!({"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}),
        None => json!({"type": "array", "items": {"type": "number"}}),
    };
    object(
        "foxglove.CameraCalibration",
        json!({
            "timestamp": time_schema(),
            "frame_id": {"type": "string"},
            "width": {"type": "integer", "minimum": 0},
            "height": {"type": "integer", "minimum": 0},
            "distortion_model": {"type": "string"},
            "D": arr(None),
            "K": arr(Some(9)),
            "R": arr(Some(9)),
            "P": arr(Some(12))
        }),
    )
}

/// JSON schema of foxglove.FrameTransform.
pub fn frame_transform_schema() -> Value {
    object(
        "foxglove.FrameTransform",
        json!({
            "timestamp": time_schema(),
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": xyz_schema("foxglove.Vector3"),
            "rotation": quat_schema()
        }),
    )
}

/// JSON schema of foxglove.SceneUpdate with the primitives the writer uses (triangle lists and
/// spheres) and deletions.
pub fn scene_update_schema() -> Value {
    let triangles = object(
        "foxglove.TriangleListPrimitive",
        json!({
            "pose": pose_schema(),
            "points": {"type": "array", "items": xyz_schema("foxglove.Point3")},
            "color": color_schema(),
            "colors": {"type": "array", "items": color_schema()},
            "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}
        }),
    );
    let spheres = object(
        "foxglove.SpherePrimitive",
        json!({"pose": pose_schema(), "size": xyz_schema("foxglove.Vector3"), "color": color_schema()}),
    );
    let entity = object(
        "foxglove.SceneEntity",
        json!({
            "timestamp": time_schema(),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": time_schema(),
            "frame_locked": {"type": "boolean"},
            "triangles": {"type": "array", "items": triangles},
            "spheres": {"type": "array", "items": spheres}
        }),
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        json!({
            "timestamp": time_schema(),
            "type": {"type": "integer", "description": "0 = MATCHING_ID, 1 = ALL"},
            "id": {"type": "string"}
        }),
    );
    object(
        "foxglove.SceneUpdate",
        json!({
            "deletions": {"type": "array", "items": deletion},
            "entities": {"type": "array", "items": entity}
        }),
    )
}

/// `{sec, nsec}` of a time in ns.
pub fn time(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// A foxglove.RawImage; `data` is base64-encoded.
pub fn raw_image(
    stamp_ns: u64,
    frame_id: &str,
    width: u32,
    height: u32,
    encoding: &str,
    step: u32,
    data: &[u8],
) -> Value {
    json!({
        "timestamp": time(stamp_ns),
        "frame_id": frame_id,
        "width": width,
        "height": height,
        "encoding": encoding,
        "step": step,
        "data": base64::engine::general_purpose::STANDARD.encode(data)
    })
}

/// A foxglove.CameraCalibration of an undistorted pinhole camera.
pub fn camera_calibration(stamp_ns: u64, frame_id: &str, k: &Intrinsics) -> Value {
    json!({
        "timestamp": time(stamp_ns),
        "frame_id": frame_id,
        "width": k.width,
        "height": k.height,
        "distortion_model": "plumb_bob",
        "D": [0.0, 0.0, 0.0, 0.0, 0.0],
        "K": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "P": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    })
}

/// `{x, y, z}`.
pub fn xyz(p: [f64; 3]) -> Value {
    json!({"x": p[0], "y": p[1], "z": p[2]})
}

/// `{x, y, z, w}` of a unit quaternion given as `[x, y, z, w]`.
pub fn quat(q: [f64; 4]) -> Value {
    json!({"x": q[0], "y": q[1], "z": q[2], "w": q[3]})
}

/// `{r, g, b, a}` in [0, 1].
pub fn color(c: [f32; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

/// The identity pose.
pub fn identity_pose() -> Value {
    json!({"position": xyz([0.0; 3]), "orientation": quat([0.0, 0.0, 0.0, 1.0])})
}

/// A foxglove.FrameTransform.
pub fn frame_transform(stamp_ns: u64, parent: &str, child: &str, t: [f64; 3], q: [f64; 4]) -> Value {
    json!({
        "timestamp": time(stamp_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": xyz(t),
        "rotation": quat(q)
    })
}

/// Unit quaternion `[x, y, z, w]` of an axis-angle rotation vector (rad).
pub fn quat_from_axis_angle(r: [f64; 3]) -> [f64; 4] {
    let angle = norm(r);
    if angle < 1e-12 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let s = (angle / 2.0).sin() / angle;
    [r[0] * s, r[1] * s, r[2] * s, (angle / 2.0).cos()]
}
