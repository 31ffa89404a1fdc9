//! Records a run for Foxglove — the `mcap_writer` sink: per frame the colour and depth images,
//! the calibration, the hand meshes (segments coloured by uncertainty), the keypoints and the
//! frame transforms, as the Foxglove SDK's protobuf messages ([`crate::foxglove_msgs`]); the
//! camera streams can be ROS 2 sensor_msgs in CDR instead ([`CameraEncoding`]).
//!
//! Topics: `/camera/color` and `/camera/depth` (foxglove.RawImage or sensor_msgs/Image, rgb8 and
//! 16UC1 mm), `/camera/calibration` (foxglove.CameraCalibration or sensor_msgs/CameraInfo),
//! `/hands/mesh` and `/hands/keypoints` (foxglove.SceneUpdate in frame `camera`),
//! `/ground_truth/keypoints` (when the frame has ground truth) and `/tf` (foxglove.FrameTransforms:
//! `world` → `camera`, rotated so that the camera looks along world +x with world +z up; `camera`
//! → `hand_left` / `hand_right` at the wrist with the hand's global rotation). The file is chunked
//! (LZ4 by default, [`ChunkCompression`]) and indexed; [`McapRecorder::finish`] writes
//! the summary and is also run on drop, so an interrupted run leaves a valid file. The SDK's own
//! MCAP sink is not used: it logs a failed write (a full disk) and carries on, where a recording
//! must stop the run with an error naming the file.

use crate::error::{IoError, IoResult};
use crate::foxglove_msgs as fx;
use crate::foxglove_msgs::{MeshTopology, topics};
use crate::ros2_msgs;
use foxglove::Encode;
use foxglove::schemas::{CameraCalibration, FrameTransforms, RawImage, SceneUpdate};
use sharpy_hand::Side;
use sharpy_messages::{Frame, HandStates, Uncertainties};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// How the recorder writes the camera streams (images and calibration).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CameraEncoding {
    /// foxglove.RawImage and CameraCalibration in protobuf, what Foxglove users expect.
    #[default]
    Foxglove,
    /// ROS 2 `sensor_msgs/msg/Image` and `CameraInfo` in CDR, for ROS 2 tools.
    Ros2,
}

sharpy_core::choice_names!(CameraEncoding {
    Foxglove => "foxglove",
    Ros2 => "ros2",
});

/// How the recorder compresses its chunks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// LZ4: the cheapest compression to write and to read (a 1280×720 frame in about 9 ms of
    /// one core, against zstd's 11), files ~20 % larger than zstd's.
    #[default]
    Lz4,
    /// zstd at level 1 (about twice as fast to write as zstd's default level).
    Zstd,
    /// None: the fastest to write and read, the largest files.
    None,
}

impl ChunkCompression {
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

sharpy_core::choice_names!(ChunkCompression {
    Lz4 => "lz4",
    Zstd => "zstd",
    None => "none",
});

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
    /// One encoding buffer for every message: its capacity settles at the largest image.
    buf: Vec<u8>,
    /// Hands whose vertex count did not match the topology (mesh not drawn).
    pub meshes_skipped: u64,
}

/// The field number of `foxglove.RawImage.data`.
const RAW_IMAGE_DATA_FIELD: u32 = 6;

/// Registers the schema of the SDK message type `T`; its id.
fn add_sdk_schema<T: Encode>(w: &mut mcap::Writer<BufWriter<File>>) -> Result<u16, mcap::McapError> {
    match T::get_schema() {
        Some(s) => w.add_schema(&s.name, &s.encoding, &s.data),
        // Every foxglove schema type has one; a schemaless channel is still readable.
        None => Ok(0),
    }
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
        let protobuf = SceneUpdate::get_message_encoding();
        let (image, calib, camera_wire) = match camera {
            CameraEncoding::Foxglove => (
                add_sdk_schema::<RawImage>(&mut w),
                add_sdk_schema::<CameraCalibration>(&mut w),
                protobuf.as_str(),
            ),
            CameraEncoding::Ros2 => (
                w.add_schema(ros2_msgs::IMAGE, "ros2msg", ros2_msgs::image_schema().as_bytes()),
                w.add_schema(
                    ros2_msgs::CAMERA_INFO,
                    "ros2msg",
                    ros2_msgs::camera_info_schema().as_bytes(),
                ),
                "cdr",
            ),
        };
        let (image, calib) = (image.map_err(werr)?, calib.map_err(werr)?);
        let scene = add_sdk_schema::<SceneUpdate>(&mut w).map_err(werr)?;
        let tf = add_sdk_schema::<FrameTransforms>(&mut w).map_err(werr)?;
        let mut channel = |s: u16, topic: &str, encoding: &str| w.add_channel(s, topic, encoding, &none);
        let ch = Channels {
            color: channel(image, topics::COLOR, camera_wire).map_err(werr)?,
            depth: channel(image, topics::DEPTH, camera_wire).map_err(werr)?,
            calibration: channel(calib, topics::CALIBRATION, camera_wire).map_err(werr)?,
            mesh: channel(scene, topics::MESH, &protobuf).map_err(werr)?,
            keypoints: channel(scene, topics::KEYPOINTS, &protobuf).map_err(werr)?,
            gt_keypoints: channel(scene, topics::GT_KEYPOINTS, &protobuf).map_err(werr)?,
            tf: channel(tf, topics::TF, &protobuf).map_err(werr)?,
        };
        Ok(Self {
            path,
            writer: Some(w),
            ch,
            camera,
            buf: Vec::new(),
            meshes_skipped: 0,
        })
    }

    /// Encodes the SDK message `msg` and writes it on `channel` at the frame's time.
    fn put<T: Encode>(&mut self, channel: u16, frame: &Frame, msg: &T) -> IoResult<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let done = msg
            .encode(&mut buf)
            .map_err(|e| IoError::format(&self.path, format!("encoding a message: {e}")))
            .and_then(|()| self.put_bytes(channel, frame, &buf));
        self.buf = buf;
        done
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
        self.write_camera(frame)?;
        let scene = fx::hand_scene(frame.timestamp_ns, states, uncertainty, topology);
        self.meshes_skipped += scene.meshes_skipped;
        self.put(self.ch.tf, frame, &scene.transforms)?;
        self.put(self.ch.mesh, frame, &scene.meshes)?;
        self.put(self.ch.keypoints, frame, &scene.keypoints)?;
        if let Some(gt) = fx::ground_truth_keypoints(frame) {
            self.put(self.ch.gt_keypoints, frame, &gt)?;
        }
        Ok(())
    }

    /// The colour and depth image and the calibration of `frame`, in the recorder's encoding.
    fn write_camera(&mut self, frame: &Frame) -> IoResult<()> {
        let t = frame.timestamp_ns;
        match self.camera {
            CameraEncoding::Foxglove => {
                let rgb = frame.color.data().as_flattened();
                self.put_raw_image(self.ch.color, frame, &fx::color_header(frame), rgb.len(), |d| {
                    d.copy_from_slice(rgb)
                })?;
                let depth_len = 2 * frame.depth.data().len();
                self.put_raw_image(self.ch.depth, frame, &fx::depth_header(frame), depth_len, |d| {
                    fx::write_depth_le(&frame.depth, d)
                })?;
                self.put(self.ch.calibration, frame, &fx::calibration(t, &frame.intrinsics))
            }
            CameraEncoding::Ros2 => {
                let (w, h) = frame.color.size();
                let (dw, dh) = frame.depth.size();
                let rgb = frame.color.data().as_flattened();
                let color = ros2_msgs::image(t, fx::CAMERA_FRAME, (w, h), "rgb8", w * 3, |d| {
                    d.copy_from_slice(rgb)
                });
                self.put_bytes(self.ch.color, frame, &color)?;
                let depth = ros2_msgs::image(t, fx::CAMERA_FRAME, (dw, dh), "16UC1", dw * 2, |d| {
                    fx::write_depth_le(&frame.depth, d)
                });
                self.put_bytes(self.ch.depth, frame, &depth)?;
                let info = ros2_msgs::camera_info(t, fx::CAMERA_FRAME, &frame.intrinsics);
                self.put_bytes(self.ch.calibration, frame, &info)
            }
        }
    }

    /// Writes a RawImage whose `data` is the `len` bytes `fill` writes: `header` (data empty, so
    /// absent from its encoding) and then field 6 appended by hand. Protobuf readers take fields
    /// in any order, and this way the pixels are copied once, from the frame into the message.
    fn put_raw_image(
        &mut self,
        channel: u16,
        frame: &Frame,
        header: &RawImage,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> IoResult<()> {
        use prost::encoding::{WireType, encode_key, encode_varint};
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let done = header
            .encode(&mut buf)
            .map_err(|e| IoError::format(&self.path, format!("encoding a message: {e}")))
            .and_then(|()| {
                encode_key(RAW_IMAGE_DATA_FIELD, WireType::LengthDelimited, &mut buf);
                encode_varint(len as u64, &mut buf);
                let start = buf.len();
                buf.resize(start + len, 0);
                fill(&mut buf[start..]);
                self.put_bytes(channel, frame, &buf)
            });
        self.buf = buf;
        done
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
