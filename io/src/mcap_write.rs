//! Records a run for Foxglove — the `mcap_writer` sink: per frame the colour and depth images,
//! the calibration, the hand meshes (segments coloured by uncertainty), the keypoints and the
//! frame transforms. The camera streams are ROS 2 sensor_msgs in CDR by default (the image bytes
//! as they are; [`crate::ros2_msgs`]) or foxglove JSON with base64 bytes ([`CameraEncoding`]);
//! the rest are JSON-encoded foxglove messages (see [`crate::foxglove_json`]).
//!
//! Topics: `/camera/color` and `/camera/depth` (sensor_msgs/Image or foxglove.RawImage, rgb8 and
//! 16UC1 mm), `/camera/calibration` (sensor_msgs/CameraInfo or foxglove.CameraCalibration),
//! `/hands/mesh` and `/hands/keypoints` (foxglove.SceneUpdate in frame `camera`),
//! `/ground_truth/keypoints` (when the frame has ground truth) and `/tf` (foxglove.FrameTransform:
//! `world` → `camera`, rotated so that the camera looks along world +x with world +z up; `camera`
//! → `hand_left` / `hand_right` at the wrist with the hand's global rotation). The file is chunked
//! (zstd level 1 by default, [`ChunkCompression`]) and indexed; [`McapRecorder::finish`] writes
//! the summary and is also run on drop, so an interrupted run leaves a valid file.

use crate::error::{IoError, IoResult};
use crate::foxglove_json as fx;
use crate::ros2_msgs;
use serde_json::{Value, json};
use sharpy_hand::{CorrespondenceSpace, HandModel, Side};
use sharpy_messages::{Frame, HandState, HandStates, HandUncertainty, Uncertainties};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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
    pub fn from_model(model: &HandModel) -> Result<Self, String> {
        let space = CorrespondenceSpace::new(model).map_err(|e| e.to_string())?;
        Ok(Self {
            faces: model.faces.clone(),
            labels: space.vertex_labels().to_vec(),
        })
    }

    /// The built-in hand's topology.
    pub fn builtin(side: Side) -> Result<Self, String> {
        Self::from_model(&sharpy_hand::builtin::builtin_hand(side))
    }
}

/// How the recorder writes the camera streams (images and calibration).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CameraEncoding {
    /// ROS 2 `sensor_msgs/msg/Image` and `CameraInfo` in CDR: the image bytes as they are.
    #[default]
    Ros2,
    /// foxglove.RawImage and CameraCalibration in JSON, the image bytes as base64 (a third
    /// larger, and several times slower to write and to read).
    FoxgloveJson,
}

impl CameraEncoding {
    /// The names [`Self::parse`] reads (the default first).
    pub const NAMES: &'static [&'static str] = &["ros2", "json"];

    /// The encoding's name (what [`Self::parse`] reads).
    pub fn name(self) -> &'static str {
        match self {
            Self::Ros2 => "ros2",
            Self::FoxgloveJson => "json",
        }
    }

    /// Parses `ros2` or `json`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "ros2" => Some(Self::Ros2),
            "json" => Some(Self::FoxgloveJson),
            _ => None,
        }
    }
}

/// How the recorder compresses its chunks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// zstd at level 1: about twice as fast to write as zstd's default level, files ~10 % larger.
    #[default]
    Zstd,
    /// LZ4.
    Lz4,
    /// None: the fastest to write and read, the largest files.
    None,
}

impl ChunkCompression {
    /// The names [`Self::parse`] reads (the default first).
    pub const NAMES: &'static [&'static str] = &["zstd", "lz4", "none"];

    /// The compression's name (what [`Self::parse`] reads).
    pub fn name(self) -> &'static str {
        match self {
            Self::Zstd => "zstd",
            Self::Lz4 => "lz4",
            Self::None => "none",
        }
    }

    /// Parses `zstd`, `lz4` or `none`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "zstd" => Some(Self::Zstd),
            "lz4" => Some(Self::Lz4),
            "none" => Some(Self::None),
            _ => None,
        }
    }

    fn codec(self) -> Option<mcap::Compression> {
        match self {
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::None => None,
        }
    }

    /// The codec's level (0: the library's default).
    fn level(self) -> u32 {
        match self {
            Self::Zstd => 1,
            Self::Lz4 | Self::None => 0,
        }
    }
}

struct Channels {
    color: u16,
    depth: u16,
    calibration: u16,
    mesh: u16,
    keypoints: u16,
    gt_keypoints: u16,
    tf: u16,
}

/// An open MCAP recording.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    ch: Channels,
    camera: CameraEncoding,
    /// Hands whose vertex count did not match the topology (mesh not drawn).
    pub meshes_skipped: u64,
}

impl McapRecorder {
    /// Creates (truncates) `path` and registers the schemas and channels, the camera streams in
    /// the default [`CameraEncoding`].
    pub fn create(path: impl AsRef<Path>) -> IoResult<Self> {
        Self::create_with(path, CameraEncoding::default(), ChunkCompression::default())
    }

    /// [`Self::create`] with the camera streams in `camera` and the chunks compressed by
    /// `compression`.
    pub fn create_with(
        path: impl AsRef<Path>,
        camera: CameraEncoding,
        compression: ChunkCompression,
    ) -> IoResult<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|e| IoError::io(&path, e))?;
        let werr = |source| IoError::McapWrite {
            path: path.clone(),
            source,
        };
        // One compression thread: the pipeline's worker pool owns the CPU budget.
        let mut w = mcap::WriteOptions::new()
            .compression_threads(0)
            .compression(compression.codec())
            .compression_level(compression.level())
            .library("sharpy")
            .create(BufWriter::new(file))
            .map_err(werr)?;
        let none = BTreeMap::new();
        let (image, calib, camera_wire) = match camera {
            CameraEncoding::Ros2 => (
                w.add_schema(ros2_msgs::IMAGE, "ros2msg", ros2_msgs::image_schema().as_bytes()),
                w.add_schema(
                    ros2_msgs::CAMERA_INFO,
                    "ros2msg",
                    ros2_msgs::camera_info_schema().as_bytes(),
                ),
                "cdr",
            ),
            CameraEncoding::FoxgloveJson => (
                w.add_schema(
                    "foxglove.RawImage",
                    "jsonschema",
                    fx::raw_image_schema().to_string().as_bytes(),
                ),
                w.add_schema(
                    "foxglove.CameraCalibration",
                    "jsonschema",
                    fx::camera_calibration_schema().to_string().as_bytes(),
                ),
                "json",
            ),
        };
        let (image, calib) = (image.map_err(werr)?, calib.map_err(werr)?);
        let mut schema = |name: &str, s: Value| w.add_schema(name, "jsonschema", s.to_string().as_bytes());
        let scene = schema("foxglove.SceneUpdate", fx::scene_update_schema()).map_err(werr)?;
        let tf = schema("foxglove.FrameTransform", fx::frame_transform_schema()).map_err(werr)?;
        let mut channel = |s: u16, topic: &str, encoding: &str| w.add_channel(s, topic, encoding, &none);
        let ch = Channels {
            color: channel(image, "/camera/color", camera_wire).map_err(werr)?,
            depth: channel(image, "/camera/depth", camera_wire).map_err(werr)?,
            calibration: channel(calib, "/camera/calibration", camera_wire).map_err(werr)?,
            mesh: channel(scene, "/hands/mesh", "json").map_err(werr)?,
            keypoints: channel(scene, "/hands/keypoints", "json").map_err(werr)?,
            gt_keypoints: channel(scene, "/ground_truth/keypoints", "json").map_err(werr)?,
            tf: channel(tf, "/tf", "json").map_err(werr)?,
        };
        Ok(Self {
            path,
            writer: Some(w),
            ch,
            camera,
            meshes_skipped: 0,
        })
    }

    fn put(&mut self, channel: u16, frame: &Frame, v: &Value) -> IoResult<()> {
        self.put_bytes(channel, frame, v.to_string().as_bytes())
    }

    fn put_bytes(&mut self, channel: u16, frame: &Frame, bytes: &[u8]) -> IoResult<()> {
        let Some(w) = self.writer.as_mut() else {
            return Err(IoError::format(&self.path, "recording already finished"));
        };
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: frame.index as u32,
            log_time: frame.timestamp_ns,
            publish_time: frame.timestamp_ns,
        };
        w.write_to_known_channel(&header, bytes)
            .map_err(|source| IoError::McapWrite {
                path: self.path.clone(),
                source,
            })
    }

    /// Writes one frame with its hand estimates. `topology(side)` gives the mesh topology for a
    /// hand (the writer skips the mesh of a hand whose vertices do not match it).
    pub fn write_frame<'t>(
        &mut self,
        frame: &Frame,
        states: Option<&HandStates>,
        uncertainty: Option<&Uncertainties>,
        topology: &dyn Fn(Side) -> Option<&'t MeshTopology>,
    ) -> IoResult<()> {
        let t = frame.timestamp_ns;
        self.write_camera(frame)?;
        self.put(
            self.ch.tf,
            frame,
            &fx::frame_transform(t, "world", "camera", [0.0; 3], WORLD_FROM_CAMERA),
        )?;

        let hands: &[HandState] = states.map_or(&[], |s| &s.hands);
        let mut meshes = Vec::new();
        let mut keypoints = Vec::new();
        for hand in hands {
            let unc = uncertainty.and_then(|u| u.hands.iter().find(|x| x.side == hand.side));
            let name = format!("hand_{}", hand.side.name());
            let q = fx::quat_from_axis_angle(hand.pose.global_rot);
            self.put(
                self.ch.tf,
                frame,
                &fx::frame_transform(t, "camera", &name, hand.keypoints[0], q),
            )?;
            match topology(hand.side).and_then(|topo| mesh_entity(t, &name, hand, unc, topo)) {
                Some(e) => meshes.push(e),
                None => {
                    if !hand.vertices.is_empty() {
                        self.meshes_skipped += 1;
                    }
                }
            }
            let colors: Vec<[f32; 4]> = (0..21)
                .map(|k| {
                    let bad = unc
                        .and_then(|u| u.uncertain_keypoints.get(k))
                        .copied()
                        .unwrap_or(false);
                    if bad { ERROR_PRONE } else { KEYPOINT }
                })
                .collect();
            keypoints.push(sphere_entity(t, &name, &hand.keypoints, &colors));
        }
        self.put(self.ch.mesh, frame, &scene_update(t, meshes))?;
        self.put(self.ch.keypoints, frame, &scene_update(t, keypoints))?;
        if let Some(gt) = &frame.ground_truth {
            let ents = gt
                .hands
                .iter()
                .map(|h| {
                    sphere_entity(
                        t,
                        &format!("gt_{}", h.side.name()),
                        &h.keypoints,
                        &[GT_KEYPOINT; 21],
                    )
                })
                .collect();
            self.put(self.ch.gt_keypoints, frame, &scene_update(t, ents))?;
        }
        Ok(())
    }

    /// The colour and depth image and the calibration of `frame`, in the recorder's encoding.
    fn write_camera(&mut self, frame: &Frame) -> IoResult<()> {
        let t = frame.timestamp_ns;
        let (w, h) = frame.color.size();
        let (dw, dh) = frame.depth.size();
        let rgb = frame.color.data().as_flattened();
        // 16UC1 little-endian, as both encodings declare.
        let depth_bytes = |dst: &mut [u8]| {
            for (d, v) in dst.chunks_exact_mut(2).zip(frame.depth.data()) {
                d.copy_from_slice(&v.to_le_bytes());
            }
        };
        match self.camera {
            CameraEncoding::Ros2 => {
                let color = ros2_msgs::image(t, "camera", (w, h), "rgb8", w * 3, |d| d.copy_from_slice(rgb));
                self.put_bytes(self.ch.color, frame, &color)?;
                let depth = ros2_msgs::image(t, "camera", (dw, dh), "16UC1", dw * 2, depth_bytes);
                self.put_bytes(self.ch.depth, frame, &depth)?;
                let info = ros2_msgs::camera_info(t, "camera", &frame.intrinsics);
                self.put_bytes(self.ch.calibration, frame, &info)
            }
            CameraEncoding::FoxgloveJson => {
                self.put(
                    self.ch.color,
                    frame,
                    &fx::raw_image(t, "camera", w, h, "rgb8", w * 3, rgb),
                )?;
                let mut depth = vec![0u8; 2 * frame.depth.data().len()];
                depth_bytes(&mut depth);
                self.put(
                    self.ch.depth,
                    frame,
                    &fx::raw_image(t, "camera", dw, dh, "16UC1", dw * 2, &depth),
                )?;
                self.put(
                    self.ch.calibration,
                    frame,
                    &fx::camera_calibration(t, "camera", &frame.intrinsics),
                )
            }
        }
    }

    /// Writes the summary and index and closes the file. Safe to call twice; later writes fail.
    pub fn finish(&mut self) -> IoResult<()> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|source| IoError::McapWrite {
                path: self.path.clone(),
                source,
            })?;
            let mut buf = w.into_inner();
            std::io::Write::flush(&mut buf).map_err(|e| IoError::io(&self.path, e))?;
        }
        Ok(())
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // A recorder dropped without `finish` (a panic elsewhere) still leaves a valid file.
        let _ = self.finish();
    }
}

/// A SceneUpdate replacing everything on its topic by `entities` (a hand that disappears must
/// not stay on screen).
fn scene_update(t: u64, entities: Vec<Value>) -> Value {
    json!({
        "deletions": [{"timestamp": fx::time(t), "type": 1, "id": ""}],
        "entities": entities
    })
}

fn entity(t: u64, id: &str, key: &str, primitives: Vec<Value>) -> Value {
    let mut e = json!({
        "timestamp": fx::time(t),
        "frame_id": "camera",
        "id": id,
        "lifetime": fx::time(0),
        "frame_locked": false,
        "triangles": [],
        "spheres": []
    });
    e[key] = Value::Array(primitives);
    e
}

fn sphere_entity(t: u64, id: &str, points: &[[f64; 3]; 21], colors: &[[f32; 4]]) -> Value {
    let spheres = points
        .iter()
        .zip(colors)
        .map(|(p, c)| {
            json!({
                "pose": {"position": fx::xyz(*p), "orientation": fx::quat([0.0, 0.0, 0.0, 1.0])},
                "size": fx::xyz([KEYPOINT_SIZE; 3]),
                "color": fx::color(*c)
            })
        })
        .collect();
    entity(t, &format!("{id}_keypoints"), "spheres", spheres)
}

/// The colour of a vertex with segment `label` under the hand's uncertainty verdict.
pub fn segment_color(label: u8, unc: Option<&HandUncertainty>) -> [f32; 4] {
    match unc.and_then(|u| u.segments.get(label as usize)) {
        Some(s) if s.unobserved => UNOBSERVED,
        Some(s) if s.error_2d || s.error_3d => ERROR_PRONE,
        _ => SKIN,
    }
}

/// The hand mesh as an indexed triangle list with per-vertex colours; `None` when the vertices
/// do not fit the topology.
fn mesh_entity(
    t: u64,
    id: &str,
    hand: &HandState,
    unc: Option<&HandUncertainty>,
    topo: &MeshTopology,
) -> Option<Value> {
    let n = hand.vertices.len();
    if n == 0 || n != topo.labels.len() || topo.faces.iter().flatten().any(|&i| i as usize >= n) {
        return None;
    }
    let points: Vec<Value> = hand
        .vertices
        .iter()
        .map(|v| fx::xyz([f64::from(v[0]), f64::from(v[1]), f64::from(v[2])]))
        .collect();
    let colors: Vec<Value> = topo
        .labels
        .iter()
        .map(|&l| fx::color(segment_color(l, unc)))
        .collect();
    let indices: Vec<u32> = topo.faces.iter().flatten().copied().collect();
    let tri = json!({
        "pose": fx::identity_pose(),
        "points": points,
        "color": fx::color(SKIN),
        "colors": colors,
        "indices": indices
    });
    Some(entity(t, &format!("{id}_mesh"), "triangles", vec![tri]))
}
