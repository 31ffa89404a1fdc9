//! Streams RGB-D frames out of a RealSense recording (the ROS 1 bag that the RealSense Viewer and
//! `rs-record` write) — the `realsense_bag` source. The depth camera's own images are registered
//! onto the colour grid with the bag's own intrinsics, extrinsics and depth unit.
//!
//! The layout is librealsense's (`src/media/ros/ros_file_format.h`), per stream
//! `/device_<d>/sensor_<s>/<Stream>_<i>`:
//! - `…/image/data`: `sensor_msgs/Image` (depth `mono16` in depth units, colour `rgb8`, …);
//! - `…/info/camera_info`: `sensor_msgs/CameraInfo` (K, the distortion model and coefficients);
//! - `…/tf/<g>`: `geometry_msgs/Transform`, the extrinsic from the reference stream of group
//!   `g` (usually the depth stream) to this stream, p_stream = R·p_ref + t;
//! - `/device_<d>/sensor_<s>/option/Depth_Units/value`: `std_msgs/Float32`, metres per unit.
//!
//! The first `Color_*` stream is the colour, the first `Depth_*` the depth. Frames are paired by
//! the images' header stamps (the camera's clock), as the MCAP reader pairs them.

use crate::calibration::{DepthRegistration, RigCalibration};
use crate::camera_msgs;
use crate::error::{IoError, IoResult};
use crate::frame_pairing::FramePairer;
use crate::ros1_msgs::{self, CameraInfo, Ros1Error};
use crate::rosbag::{BagMessage, BagReader};
use crate::tf::TfError;
use sharpy_geometry::{Extrinsic, Image};
use sharpy_messages::Frame;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// Images held while the bag has not yet given both cameras' intrinsics and extrinsics (the
/// RealSense writer puts a stream's extrinsic after its first image).
const MAX_EARLY_IMAGES: usize = 16;

/// Why a bag whose streams change their `what` after the first frames is refused: the
/// registration was set up with the first.
fn changed_mid_recording(what: &str) -> String {
    format!(
        "the stream's {what} changed after the first frames (another camera mode mid-recording?): split the recording where it changes"
    )
}

/// Why a stream's extrinsic (a `geometry_msgs/Transform`) is refused.
#[derive(Debug, thiserror::Error)]
enum ExtrinsicError {
    /// The message does not decode.
    #[error("the extrinsic (transform) is refused: {0}")]
    Decode(#[source] Ros1Error),
    /// It decodes but is not a rigid transform.
    #[error("the extrinsic (transform) is refused: {0}")]
    NotRigid(#[source] TfError),
}

/// How to read a RealSense bag.
#[derive(Clone, Debug, Default)]
pub struct RealSenseBagOptions {
    /// Largest |t_colour − t_depth| for a pair, ns.
    pub tolerance_ns: u64,
    /// Metres per depth unit when the bag has no `Depth_Units` option; `None`: such a bag is
    /// refused (a guessed unit would scale every hand).
    pub depth_unit_m: Option<f64>,
}

/// What a topic of the RealSense layout is.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Topic {
    /// `<stream>/image/data`.
    Image(String),
    /// `<stream>/info/camera_info`.
    CameraInfo(String),
    /// `<stream>/tf/<group>`.
    Extrinsic(String, u32),
    /// `<sensor>/option/Depth_Units/value`.
    DepthUnits(String),
    /// Anything else (metadata, other options, device info).
    Other,
}

impl Topic {
    fn parse(topic: &str) -> Topic {
        let parts: Vec<&str> = topic.split('/').collect();
        let sensor =
            |p: &[&str]| matches!(p, ["", d, s, ..] if d.starts_with("device_") && s.starts_with("sensor_"));
        if !sensor(&parts) {
            return Topic::Other;
        }
        let stream = || parts[..4].join("/");
        match &parts[3..] {
            [_, "image", "data"] => Topic::Image(stream()),
            [_, "info", "camera_info"] => Topic::CameraInfo(stream()),
            [_, "tf", g] => g.parse().map_or(Topic::Other, |g| Topic::Extrinsic(stream(), g)),
            // librealsense writes the option's name with its spaces made underscores; older
            // recorders kept the space.
            ["option", "Depth_Units" | "Depth Units", "value"] => Topic::DepthUnits(parts[..3].join("/")),
            _ => Topic::Other,
        }
    }
}

/// The stream's name (`Color_0`) from its prefix.
fn stream_name(stream: &str) -> &str {
    stream.rsplit('/').next().unwrap_or(stream)
}

/// The sensor (`/device_0/sensor_1`) of a stream prefix.
fn sensor_of(stream: &str) -> &str {
    stream.rsplit_once('/').map_or(stream, |(s, _)| s)
}

enum Early {
    Color(u64, Image<[u8; 3]>),
    Depth(u64, Image<u16>),
}

/// Reads frames from one RealSense bag, in file order.
pub struct RealSenseBagReader {
    path: PathBuf,
    bag: Option<BagReader<BufReader<File>>>,
    opts: RealSenseBagOptions,
    color: Option<String>,
    depth: Option<String>,
    infos: BTreeMap<String, (String, CameraInfo)>,
    extrinsics: BTreeMap<String, (String, u32, Extrinsic)>,
    depth_units: BTreeMap<String, f32>,
    early: Vec<Early>,
    pairer: Option<FramePairer>,
    error: Option<IoError>,
}

impl RealSenseBagReader {
    /// Opens `path` (its content is checked as frames are read).
    pub fn open(path: impl AsRef<Path>, opts: RealSenseBagOptions) -> IoResult<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|e| IoError::io(&path, e))?;
        Ok(Self {
            bag: Some(BagReader::new(BufReader::new(file))),
            path,
            opts,
            color: None,
            depth: None,
            infos: BTreeMap::new(),
            extrinsics: BTreeMap::new(),
            depth_units: BTreeMap::new(),
            early: Vec::new(),
            pairer: None,
            error: None,
        })
    }

    /// Colour images skipped so far because no depth image was within the tolerance.
    pub fn skipped(&self) -> u64 {
        self.pairer.as_ref().map_or(0, FramePairer::skipped)
    }

    /// Colour images skipped so far because their time was before an earlier colour image's.
    pub fn skipped_backwards(&self) -> u64 {
        self.pairer.as_ref().map_or(0, FramePairer::skipped_backwards)
    }

    /// The next frame, `Ok(None)` at the end of the file. After a read error every frame that
    /// could be completed is returned first, then the error (once).
    pub fn next_frame(&mut self) -> IoResult<Option<Frame>> {
        loop {
            if let Some(f) = self.pairer.as_mut().and_then(FramePairer::pop) {
                return Ok(Some(f));
            }
            let Some(bag) = self.bag.as_mut() else {
                return match self.error.take() {
                    Some(e) => Err(e),
                    None => Ok(None),
                };
            };
            match bag.next_message() {
                Ok(Some(msg)) => {
                    if let Err(e) = self.handle(msg) {
                        self.bag = None;
                        let _ = self.resolve(true);
                        self.error = Some(e);
                        continue;
                    }
                    self.resolve(false)?;
                }
                Err(source) => {
                    self.bag = None;
                    // The damage is the error to report; frames that can still be completed are.
                    let _ = self.resolve(true);
                    self.error = Some(IoError::Bag {
                        path: self.path.clone(),
                        frames: self.pairer.as_ref().map_or(0, FramePairer::completed),
                        source,
                    });
                }
                Ok(None) => {
                    let topics = self.topic_list();
                    self.bag = None;
                    self.check_complete(&topics)?;
                    self.resolve(true)?;
                }
            }
        }
    }

    /// The bag's topics and types, for errors that must say what the file has.
    fn topic_list(&self) -> String {
        let Some(bag) = &self.bag else {
            return String::new();
        };
        let list: Vec<String> = bag
            .connections()
            .map(|(_, c)| format!("{} ({})", c.topic, c.msg_type))
            .collect();
        if list.is_empty() {
            "no topics".into()
        } else {
            list.join(", ")
        }
    }

    fn handle(&mut self, msg: BagMessage) -> IoResult<()> {
        let Some(conn) = self.bag.as_ref().and_then(|b| b.connection(msg.conn)) else {
            return Ok(());
        };
        let topic_name = conn.topic.clone();
        let t = msg.time_ns;
        let path = self.path.clone();
        let err =
            |what: Box<dyn std::error::Error + Send + Sync>| IoError::message(&path, &topic_name, t, what);
        match Topic::parse(&topic_name) {
            Topic::Image(stream) => {
                let name = stream_name(&stream);
                if self.color.is_none() && name.starts_with("Color_") {
                    self.color = Some(stream.clone());
                }
                if self.depth.is_none() && name.starts_with("Depth_") {
                    self.depth = Some(stream.clone());
                }
                let is_color = self.color.as_deref() == Some(stream.as_str());
                let is_depth = self.depth.as_deref() == Some(stream.as_str());
                if !(is_color || is_depth) {
                    return Ok(());
                }
                let m = ros1_msgs::image(&msg.data).map_err(|e| err(e.into()))?;
                let at = if m.stamp_ns == 0 { t } else { m.stamp_ns };
                let early = if is_color {
                    Early::Color(at, camera_msgs::to_color(&m).map_err(|e| err(e.into()))?)
                } else {
                    Early::Depth(at, camera_msgs::to_depth_mm(&m).map_err(|e| err(e.into()))?)
                };
                self.push(early, &topic_name, t)?;
            }
            Topic::CameraInfo(stream) => {
                let info = ros1_msgs::camera_info(&msg.data).map_err(|e| err(e.into()))?;
                let changed = self.infos.get(&stream).is_some_and(|(_, old)| {
                    (
                        old.calibration.width,
                        old.calibration.height,
                        &old.calibration.k,
                        &old.d,
                    ) != (
                        info.calibration.width,
                        info.calibration.height,
                        &info.calibration.k,
                        &info.d,
                    )
                });
                if changed && self.pairer.is_some() && self.is_tracked(&stream) {
                    return Err(err(changed_mid_recording("intrinsics").into()));
                }
                self.infos.insert(stream, (topic_name, info));
            }
            Topic::Extrinsic(stream, group) => {
                let e = ros1_msgs::transform(&msg.data)
                    .map_err(ExtrinsicError::Decode)
                    .and_then(|tf| tf.extrinsic().map_err(ExtrinsicError::NotRigid))
                    .map_err(|e| err(e.into()))?;
                let changed = self
                    .extrinsics
                    .get(&stream)
                    .is_some_and(|(_, g, old)| (*g, *old) != (group, e));
                if changed && self.pairer.is_some() && self.is_tracked(&stream) {
                    return Err(err(changed_mid_recording("extrinsic").into()));
                }
                self.extrinsics.insert(stream, (topic_name, group, e));
            }
            Topic::DepthUnits(sensor) => {
                let unit = ros1_msgs::float32(&msg.data).map_err(|e| err(e.into()))?;
                let changed = self.depth_units.get(&sensor).is_some_and(|&old| old != unit);
                if changed
                    && self.pairer.is_some()
                    && self.depth.as_deref().is_some_and(|d| sensor_of(d) == sensor)
                {
                    return Err(err(changed_mid_recording("depth unit").into()));
                }
                self.depth_units.insert(sensor, unit);
            }
            Topic::Other => return Ok(()),
        }
        // The last description may come after the first images (a stream's tf follows its
        // first image).
        if self.pairer.is_none() {
            self.pairer_ready()?;
        }
        Ok(())
    }

    /// Whether `stream` is the colour or the depth stream read.
    fn is_tracked(&self, stream: &str) -> bool {
        self.color.as_deref() == Some(stream) || self.depth.as_deref() == Some(stream)
    }

    /// Hands an image to the pairer, or holds it until the registration is known.
    fn push(&mut self, image: Early, topic: &str, t: u64) -> IoResult<()> {
        if self.pairer.is_none() {
            self.early.push(image);
            if self.early.len() > MAX_EARLY_IMAGES {
                return Err(IoError::message(
                    &self.path,
                    topic,
                    t,
                    format!(
                        "{MAX_EARLY_IMAGES} images came before the bag described both cameras; still missing: {}; topics so far: {}",
                        self.missing().join(", "),
                        self.topic_list()
                    ),
                ));
            }
            return Ok(());
        }
        if let Some(p) = self.pairer.as_mut() {
            match image {
                Early::Color(t, img) => p.push_color(t, img),
                Early::Depth(t, img) => p.push_depth(t, img),
            }
        }
        Ok(())
    }

    /// What the registration still lacks, in words.
    fn missing(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (role, stream) in [("colour", &self.color), ("depth", &self.depth)] {
            let Some(s) = stream else {
                out.push(format!(
                    "no {role} stream (…/{}_<i>/image/data)",
                    if role == "colour" { "Color" } else { "Depth" }
                ));
                continue;
            };
            if !self.infos.contains_key(s) {
                out.push(format!("no {s}/info/camera_info"));
            }
            if !self.extrinsics.contains_key(s) {
                out.push(format!("no {s}/tf/<group> (the extrinsic)"));
            }
        }
        if let Some(d) = &self.depth
            && self.opts.depth_unit_m.is_none()
            && !self.depth_units.contains_key(sensor_of(d))
        {
            out.push(format!(
                "no {}/option/Depth_Units/value (set the source's depth_unit_m to the camera's depth scale)",
                sensor_of(d)
            ));
        }
        out
    }

    /// Builds the pairer once both cameras are described; `Ok(false)` while something is missing.
    fn pairer_ready(&mut self) -> IoResult<bool> {
        if !self.missing().is_empty() {
            return Ok(false);
        }
        let (Some(color), Some(depth)) = (self.color.clone(), self.depth.clone()) else {
            return Ok(false);
        };
        let (Some(ci), Some(di), Some(ce), Some(de)) = (
            self.infos.get(&color),
            self.infos.get(&depth),
            self.extrinsics.get(&color),
            self.extrinsics.get(&depth),
        ) else {
            return Ok(false);
        };
        let intrinsics = |(topic, info): &(String, CameraInfo)| -> IoResult<sharpy_geometry::Intrinsics> {
            if info.d.iter().any(|&k| k != 0.0) {
                return Err(IoError::message(
                    &self.path,
                    topic,
                    info.calibration.stamp_ns,
                    format!(
                        "distortion model {:?} with coefficients {:?}: lens distortion is not supported (record rectified streams)",
                        info.distortion_model, info.d
                    ),
                ));
            }
            info.calibration
                .intrinsics()
                .map_err(|e| IoError::message(&self.path, topic, info.calibration.stamp_ns, e))
        };
        let (color_k, depth_k) = (intrinsics(ci)?, intrinsics(di)?);
        if ce.1 != de.1 {
            return Err(IoError::Missing {
                path: self.path.clone(),
                what: format!(
                    "{} and {} are extrinsics to different reference streams (groups {} and {}): the depth → colour transform is not known",
                    ce.0, de.0, ce.1, de.1
                ),
            });
        }
        // Each tf maps the group's reference stream into its own: depth → reference → colour.
        let depth_to_color = de.2.inverse().then(&ce.2);
        let unit = match self.depth_units.get(sensor_of(&depth)) {
            // Recorded as f32: 0.001 arrives as 0.0010000000475. Units are whole nanometres.
            Some(&u) => (f64::from(u) * 1e9).round() / 1e9,
            None => self.opts.depth_unit_m.unwrap_or(1e-3),
        };
        if !(unit.is_finite() && unit > 0.0 && unit <= 1.0) {
            return Err(IoError::Missing {
                path: self.path.clone(),
                what: format!(
                    "{}/option/Depth_Units/value is {unit}: metres per depth unit must lie in (0, 1]",
                    sensor_of(&depth)
                ),
            });
        }
        let rig = RigCalibration {
            color: color_k,
            depth: depth_k,
            depth_to_color,
            depth_unit_m: unit,
        };
        let registration = DepthRegistration::new(&rig).map_err(|source| IoError::Registration {
            path: self.path.clone(),
            context: format!("the cameras of {} and {} cannot be registered", ci.0, di.0),
            source,
        })?;
        let mut pairer = FramePairer::new(self.opts.tolerance_ns).with_registration(registration);
        pairer.push_calibration(0, color_k);
        for image in self.early.drain(..) {
            match image {
                Early::Color(t, img) => pairer.push_color(t, img),
                Early::Depth(t, img) => pairer.push_depth(t, img),
            }
        }
        self.pairer = Some(pairer);
        Ok(true)
    }

    /// At the end of the file: refuses a bag that never described both cameras.
    fn check_complete(&self, topics: &str) -> IoResult<()> {
        if self.pairer.is_some() {
            return Ok(());
        }
        let missing = self.missing();
        if missing.is_empty() {
            return Ok(());
        }
        Err(IoError::Missing {
            path: self.path.clone(),
            what: format!(
                "not a RealSense recording this source can track: {}; topics: {topics}",
                missing.join(", ")
            ),
        })
    }

    /// Turns pending colour images into frames once their partners are known (or at `end`).
    fn resolve(&mut self, end: bool) -> IoResult<()> {
        let Some(p) = self.pairer.as_mut() else {
            return Ok(());
        };
        p.resolve(end).map_err(|e| IoError::Missing {
            path: self.path.clone(),
            what: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests;
