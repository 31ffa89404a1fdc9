//! One frame of a run as the Foxglove SDK's typed messages (protobuf schemas of the `foxglove`
//! crate): what the MCAP writer records and what a live viewer is sent, built in one place.
//!
//! The scene is in the `camera` frame (x right, y down, z forward, metres); [`WORLD_FROM_CAMERA`]
//! turns it so that Foxglove's 3D panel shows world +z up.

use foxglove::schemas::{
    CameraCalibration, Color, FrameTransform, FrameTransforms, Point3, Pose, Quaternion, RawImage,
    SceneEntity, SceneEntityDeletion, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive,
    Vector3, scene_entity_deletion,
};
use sharpy_geometry::{Image, Intrinsics};
use sharpy_hand::correspondence::CorrespondenceError;
use sharpy_hand::{CorrespondenceSpace, HandModel, NUM_KEYPOINTS, Side};
use sharpy_messages::{Frame, HandState, HandStates, HandUncertainty, Uncertainties};

/// The topics a run is published on, by the recorder and the live view alike.
pub mod topics {
    /// The colour image.
    pub const COLOR: &str = "/camera/color";
    /// The registered depth image.
    pub const DEPTH: &str = "/camera/depth";
    /// The camera calibration.
    pub const CALIBRATION: &str = "/camera/calibration";
    /// The hand meshes.
    pub const MESH: &str = "/hands/mesh";
    /// The estimated keypoints.
    pub const KEYPOINTS: &str = "/hands/keypoints";
    /// The ground-truth keypoints.
    pub const GT_KEYPOINTS: &str = "/ground_truth/keypoints";
    /// The frame transforms.
    pub const TF: &str = "/tf";
}

/// Mesh colour of a segment that is neither unobserved nor error-prone (skin).
pub const SKIN: [f32; 4] = [0.93, 0.74, 0.62, 0.9];
/// Mesh colour of an unobserved segment.
pub const UNOBSERVED: [f32; 4] = [0.55, 0.55, 0.55, 0.9];
/// Mesh colour of an error-prone segment (2D or 3D).
pub const ERROR_PRONE: [f32; 4] = [0.9, 0.12, 0.12, 0.9];
/// Colour of a trusted estimated keypoint.
pub const KEYPOINT: [f32; 4] = [0.15, 0.45, 0.95, 1.0];
/// Colour of a ground-truth keypoint.
pub const GT_KEYPOINT: [f32; 4] = [0.1, 0.8, 0.2, 1.0];
/// Diameter of keypoint spheres, m.
pub const KEYPOINT_SIZE: f64 = 0.012;
/// The frame id of the camera (images, calibration, hand meshes and keypoints).
pub const CAMERA_FRAME: &str = "camera";
/// The frame id of the root the camera hangs from in `/tf`.
pub const WORLD_FRAME: &str = "world";

/// Rotation `world ← camera` as a quaternion [x, y, z, w]: camera z (forward) → world x, camera
/// x (right) → world −y, camera y (down) → world −z.
pub const WORLD_FROM_CAMERA: [f64; 4] = [-0.5, 0.5, -0.5, 0.5];

/// What the writer needs of a hand model to draw its posed vertices: the triangles and each
/// vertex's segment label.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshTopology {
    /// Triangles (vertex indices).
    pub faces: Vec<[u32; 3]>,
    /// Segment label (0..20) of each vertex.
    pub labels: Vec<u8>,
}

impl MeshTopology {
    /// Faces and labels of `model` (labels from its correspondence space, as the tracker uses).
    pub fn from_model(model: &HandModel) -> Result<Self, CorrespondenceError> {
        let space = CorrespondenceSpace::new(model)?;
        Ok(Self {
            faces: model.faces.clone(),
            labels: space.vertex_labels().to_vec(),
        })
    }

    /// The built-in hand's topology.
    pub fn builtin(side: Side) -> Result<Self, CorrespondenceError> {
        Self::from_model(&sharpy_hand::builtin::builtin_hand(side))
    }
}

/// A frame time in nanoseconds as a protobuf timestamp (seconds saturate at 2106).
pub fn timestamp(ns: u64) -> Timestamp {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

fn color(c: [f32; 4]) -> Color {
    let [r, g, b, a] = c.map(f64::from);
    Color { r, g, b, a }
}

fn vector3([x, y, z]: [f64; 3]) -> Vector3 {
    Vector3 { x, y, z }
}

fn quaternion([x, y, z, w]: [f64; 4]) -> Quaternion {
    Quaternion { x, y, z, w }
}

fn identity_pose() -> Pose {
    Pose {
        position: Some(vector3([0.0; 3])),
        orientation: Some(quaternion([0.0, 0.0, 0.0, 1.0])),
    }
}

/// The unit quaternion [x, y, z, w] of the axis-angle vector `r` (angle = |r|, radians).
pub fn quat_from_axis_angle(r: [f64; 3]) -> [f64; 4] {
    let angle = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if angle < 1e-12 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let s = (angle / 2.0).sin() / angle;
    [r[0] * s, r[1] * s, r[2] * s, (angle / 2.0).cos()]
}

/// A RawImage of `size` pixels from the camera without its pixel bytes (`data` empty), for a
/// writer that appends them itself.
pub fn image_header(stamp_ns: u64, (width, height): (u32, u32), encoding: &str, step: u32) -> RawImage {
    RawImage {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: CAMERA_FRAME.to_string(),
        width,
        height,
        encoding: encoding.to_string(),
        step,
        data: Default::default(),
    }
}

/// The colour image's header (`rgb8`); its bytes are `frame.color.data().as_flattened()`.
pub fn color_header(frame: &Frame) -> RawImage {
    let (w, h) = frame.color.size();
    image_header(frame.timestamp_ns, (w, h), "rgb8", w * 3)
}

/// The depth image's header (`16UC1`, millimetres); its bytes are [`write_depth_le`]'s.
pub fn depth_header(frame: &Frame) -> RawImage {
    let (w, h) = frame.depth.size();
    image_header(frame.timestamp_ns, (w, h), "16UC1", w * 2)
}

/// Writes the depth samples into `dst` (2 bytes each) little-endian, as Foxglove and ROS 2
/// (`is_bigendian` 0) read `16UC1`.
pub fn write_depth_le(depth: &Image<u16>, dst: &mut [u8]) {
    for (d, v) in dst.chunks_exact_mut(2).zip(depth.data()) {
        d.copy_from_slice(&v.to_le_bytes());
    }
}

/// The colour image as a RawImage (`rgb8`).
pub fn color_image(frame: &Frame) -> RawImage {
    RawImage {
        data: foxglove::bytes::Bytes::copy_from_slice(frame.color.data().as_flattened()),
        ..color_header(frame)
    }
}

/// The depth image as a RawImage (`16UC1`, millimetres).
pub fn depth_image(frame: &Frame) -> RawImage {
    let mut bytes = vec![0u8; 2 * frame.depth.data().len()];
    write_depth_le(&frame.depth, &mut bytes);
    RawImage {
        data: bytes.into(),
        ..depth_header(frame)
    }
}

/// The pinhole calibration (no distortion: sharpy's frames are undistorted and registered).
pub fn calibration(stamp_ns: u64, k: &Intrinsics) -> CameraCalibration {
    CameraCalibration {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: CAMERA_FRAME.to_string(),
        width: k.width,
        height: k.height,
        distortion_model: "plumb_bob".to_string(),
        d: vec![0.0; 5],
        k: vec![k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

fn transform(stamp_ns: u64, parent: &str, child: &str, t: [f64; 3], q: [f64; 4]) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(stamp_ns)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(vector3(t)),
        rotation: Some(quaternion(q)),
    }
}

/// The frame name of a hand in `/tf` (`hand_left`, `hand_right`).
pub fn hand_frame(side: Side) -> String {
    format!("hand_{}", side.name())
}

/// `world` → `camera`, and `camera` → each hand's frame at its wrist with its global rotation.
pub fn transforms(stamp_ns: u64, hands: &[HandState]) -> FrameTransforms {
    let camera = transform(stamp_ns, WORLD_FRAME, CAMERA_FRAME, [0.0; 3], WORLD_FROM_CAMERA);
    let hands = hands.iter().map(|h| {
        let q = quat_from_axis_angle(h.pose.global_rot);
        transform(stamp_ns, CAMERA_FRAME, &hand_frame(h.side), h.keypoints[0], q)
    });
    FrameTransforms {
        transforms: std::iter::once(camera).chain(hands).collect(),
    }
}

/// A SceneUpdate replacing everything on its topic by `entities` (a hand that disappears must
/// not stay on screen).
pub fn scene_update(stamp_ns: u64, entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(timestamp(stamp_ns)),
            r#type: scene_entity_deletion::Type::All as i32,
            id: String::new(),
        }],
        entities,
    }
}

fn entity(stamp_ns: u64, id: String) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: CAMERA_FRAME.to_string(),
        id,
        ..Default::default()
    }
}

/// Spheres at the 21 keypoints, each in its colour; the entity is `{id}_keypoints`.
pub fn keypoint_entity(
    stamp_ns: u64,
    id: &str,
    points: &[[f64; 3]; NUM_KEYPOINTS],
    colors: &[[f32; 4]],
) -> SceneEntity {
    let spheres = points
        .iter()
        .zip(colors)
        .map(|(p, c)| SpherePrimitive {
            pose: Some(Pose {
                position: Some(vector3(*p)),
                orientation: Some(quaternion([0.0, 0.0, 0.0, 1.0])),
            }),
            size: Some(vector3([KEYPOINT_SIZE; 3])),
            color: Some(color(*c)),
        })
        .collect();
    SceneEntity {
        spheres,
        ..entity(stamp_ns, format!("{id}_keypoints"))
    }
}

/// The estimated keypoints of `hand`: blue where trusted, red where the uncertainty node
/// marks them.
pub fn hand_keypoints(stamp_ns: u64, hand: &HandState, unc: Option<&HandUncertainty>) -> SceneEntity {
    let colors: Vec<[f32; 4]> = (0..NUM_KEYPOINTS)
        .map(|k| {
            let bad = unc
                .and_then(|u| u.uncertain_keypoints.get(k))
                .copied()
                .unwrap_or(false);
            if bad { ERROR_PRONE } else { KEYPOINT }
        })
        .collect();
    keypoint_entity(stamp_ns, &hand_frame(hand.side), &hand.keypoints, &colors)
}

/// The ground-truth keypoints of every hand in `frame` (green); `None` without ground truth.
pub fn ground_truth_keypoints(frame: &Frame) -> Option<SceneUpdate> {
    let gt = frame.ground_truth.as_ref()?;
    let t = frame.timestamp_ns;
    let ents = gt
        .hands
        .iter()
        .map(|h| {
            keypoint_entity(
                t,
                &format!("gt_{}", h.side.name()),
                &h.keypoints,
                &[GT_KEYPOINT; NUM_KEYPOINTS],
            )
        })
        .collect();
    Some(scene_update(t, ents))
}

/// The colour of a vertex with segment `label` under the hand's uncertainty verdict.
pub fn segment_color(label: u8, unc: Option<&HandUncertainty>) -> [f32; 4] {
    match unc.and_then(|u| u.segments.get(label as usize)) {
        Some(s) if s.unobserved => UNOBSERVED,
        Some(s) if s.error_2d || s.error_3d => ERROR_PRONE,
        _ => SKIN,
    }
}

/// The hand mesh as an indexed triangle list with per-vertex colours (entity `{hand}_mesh`);
/// `None` when the vertices do not fit the topology.
pub fn hand_mesh(
    stamp_ns: u64,
    hand: &HandState,
    unc: Option<&HandUncertainty>,
    topo: &MeshTopology,
) -> Option<SceneEntity> {
    let n = hand.vertices.len();
    if n == 0 || n != topo.labels.len() || topo.faces.iter().flatten().any(|&i| i as usize >= n) {
        return None;
    }
    let points = hand
        .vertices
        .iter()
        .map(|v| Point3 {
            x: f64::from(v[0]),
            y: f64::from(v[1]),
            z: f64::from(v[2]),
        })
        .collect();
    let colors = topo
        .labels
        .iter()
        .map(|&l| color(segment_color(l, unc)))
        .collect();
    let triangles = vec![TriangleListPrimitive {
        pose: Some(identity_pose()),
        points,
        color: Some(color(SKIN)),
        colors,
        indices: topo.faces.as_flattened().to_vec(),
    }];
    Some(SceneEntity {
        triangles,
        ..entity(stamp_ns, format!("{}_mesh", hand_frame(hand.side)))
    })
}

/// What a frame's hand estimates draw: the transforms, the meshes and the keypoints.
pub struct HandScene {
    /// `/tf`: `world` → `camera` → each hand.
    pub transforms: FrameTransforms,
    /// `/hands/mesh`: one mesh entity per hand whose vertices fit its topology.
    pub meshes: SceneUpdate,
    /// `/hands/keypoints`: the keypoints of every hand.
    pub keypoints: SceneUpdate,
    /// Hands with vertices whose mesh was not drawn (vertex count differs from the topology).
    pub meshes_skipped: u64,
}

/// The [`HandScene`] of `states` at `stamp_ns`, meshes coloured by `uncertainty`;
/// `topology(side)` gives the mesh topology for a hand.
pub fn hand_scene<'t>(
    stamp_ns: u64,
    states: Option<&HandStates>,
    uncertainty: Option<&Uncertainties>,
    topology: &dyn Fn(Side) -> Option<&'t MeshTopology>,
) -> HandScene {
    let hands: &[HandState] = states.map_or(&[], |s| &s.hands);
    let mut meshes = Vec::new();
    let mut keypoints = Vec::new();
    let mut meshes_skipped = 0;
    for hand in hands {
        let unc = uncertainty.and_then(|u| u.hands.iter().find(|x| x.side == hand.side));
        match topology(hand.side).and_then(|topo| hand_mesh(stamp_ns, hand, unc, topo)) {
            Some(e) => meshes.push(e),
            None => meshes_skipped += u64::from(!hand.vertices.is_empty()),
        }
        keypoints.push(hand_keypoints(stamp_ns, hand, unc));
    }
    HandScene {
        transforms: transforms(stamp_ns, hands),
        meshes: scene_update(stamp_ns, meshes),
        keypoints: scene_update(stamp_ns, keypoints),
        meshes_skipped,
    }
}
