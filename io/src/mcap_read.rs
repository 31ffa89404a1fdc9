//! Streams RGB-D frames out of an MCAP file written by any tool — the `mcap_reader` source.
//! Messages are read incrementally (no summary section needed), so a truncated file still
//! yields every frame before the damage, then a clear error.
//!
//! Channels: foxglove.RawImage / foxglove.CameraCalibration (protobuf or JSON) and ROS 2
//! sensor_msgs/msg/Image / CameraInfo and tf2_msgs/msg/TFMessage (CDR). Without explicit topics
//! the first image channel whose first message has a colour encoding is the colour stream, the
//! first with a depth encoding the depth stream. The colour intrinsics are the calibration
//! channel of the colour image's frame (its `frame_id`, else the `camera_info` beside its topic,
//! else the first calibration channel).
//!
//! Depth whose frame is not the colour image's, with a calibration channel of its own (a ROS 2
//! camera's `/camera/depth/image_rect_raw` with `/camera/depth/camera_info`), is the depth
//! camera's own: it is registered onto the colour grid with that calibration and the transform
//! between the two frames in `/tf_static`. The streams are paired into frames by
//! [`crate::frame_pairing`].

use crate::calibration::{DepthRegistration, RigCalibration};
use crate::camera_msgs::{self, CalibrationMsg, ChannelKind};
use crate::error::{IoError, IoResult};
use crate::frame_pairing::{FramePairer, PairError};
use crate::mcap_records::{Messages, RecordError};
use crate::tf::{TfTree, decode_tf_message};
use sharpy_geometry::Intrinsics;
use sharpy_messages::Frame;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// The longest MCAP record (and chunk, compressed or not) read, bytes: a 4K RGB image is 25 MB.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// Which topics to read and how to pair them.
#[derive(Clone, Debug, Default)]
pub struct McapReadOptions {
    /// Colour topic; `None`: the first colour image channel.
    pub color_topic: Option<String>,
    /// Depth topic; `None`: the first depth image channel.
    pub depth_topic: Option<String>,
    /// Calibration topic; `None`: the first calibration channel.
    pub calibration_topic: Option<String>,
    /// Largest |t_colour − t_depth| for a pair, ns.
    pub tolerance_ns: u64,
    /// Depth from a depth camera of its own, registered onto the colour grid with a calibration
    /// file; `None`: depth already registered, or registered with the recording's own
    /// calibration and `/tf_static` (see the module docs).
    pub registration: Option<DepthRegistration>,
}

/// Whether calibration channel `c` describes `stream`'s camera: the same frame, or, where either
/// names no frame, a topic in the same namespace (`/camera/color/camera_info` beside
/// `/camera/color/image_raw`).
fn describes(c: &Candidate, stream: &Stream) -> bool {
    if !stream.frame_id.is_empty() && !c.frame_id.is_empty() {
        return c.frame_id == stream.frame_id;
    }
    let namespace = |t: &str| t.rsplit_once('/').map(|(ns, _)| ns.to_string());
    namespace(&c.topic).is_some() && namespace(&c.topic) == namespace(&stream.topic)
}

/// The tf topic whose transforms join the cameras (a rig does not move).
const TF_STATIC: &str = "/tf_static";

/// Colour images held while it is not yet known which calibration channel is the colour camera's,
/// or whether the depth is the depth camera's own (a depth calibration may still come).
const UNDECIDED_IMAGES: usize = 8;

/// Calibration messages kept per undecided channel (only the latest and the first matter).
const MAX_BUFFERED: usize = 2 * crate::frame_pairing::MAX_PENDING;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Color,
    Depth,
    /// The colour camera's calibration.
    Calibration,
    /// The depth camera's calibration (depth not registered to colour).
    DepthCalibration,
    /// A calibration channel not yet assigned: its messages wait in `candidates`.
    Candidate,
    Tf,
    Ignored,
}

struct ChannelInfo {
    topic: String,
    kind: Option<ChannelKind>,
    role: Option<Role>,
    first_encoding: Option<String>,
}

/// An image stream's topic and camera frame, from its first message.
#[derive(Clone, Debug)]
struct Stream {
    topic: String,
    frame_id: String,
}

/// A calibration channel not yet assigned, with its messages so far.
struct Candidate {
    id: u16,
    topic: String,
    frame_id: String,
    messages: Vec<(u64, Intrinsics)>,
}

/// Whether the depth stream is registered to colour already, is the depth camera's own, or is
/// not known yet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Alignment {
    Undecided,
    Registered,
    /// Own camera; the registration is set on the pairer once built.
    OwnCamera {
        built: bool,
    },
}

/// Reads frames from one MCAP file, in file order.
pub struct McapFrameReader {
    path: PathBuf,
    messages: Option<Messages<BufReader<File>>>,
    opts: McapReadOptions,
    channels: BTreeMap<u16, ChannelInfo>,
    color: Option<Stream>,
    depth: Option<Stream>,
    calib_chosen: bool,
    candidates: Vec<Candidate>,
    depth_calibration: Option<(String, Intrinsics)>,
    color_intrinsics: Option<Intrinsics>,
    tf: TfTree,
    alignment: Alignment,
    pairer: FramePairer,
    error: Option<IoError>,
}

impl McapFrameReader {
    /// Opens `path` (the first bytes are checked when the first frame is read).
    pub fn open(path: impl AsRef<Path>, opts: McapReadOptions) -> IoResult<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|e| IoError::io(&path, e))?;
        // Chunk CRCs are checked before any message of the chunk is yielded: a damaged chunk
        // (flipped bits in an uncompressed or lz4 chunk decode "fine") must be an error, never
        // silently wrong pixels.
        let options = mcap::sans_io::LinearReaderOptions::default()
            // A record or chunk length from the file is believed up to this: a damaged length
            // field must not become a buffer of exabytes.
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true);
        let (pairer, alignment) = match opts.registration.clone() {
            Some(r) => (
                FramePairer::new(opts.tolerance_ns).with_registration(r),
                Alignment::OwnCamera { built: true },
            ),
            None => (FramePairer::new(opts.tolerance_ns), Alignment::Undecided),
        };
        Ok(Self {
            messages: Some(Messages::new(BufReader::new(file), options)),
            path,
            pairer,
            alignment,
            opts,
            channels: BTreeMap::new(),
            color: None,
            depth: None,
            calib_chosen: false,
            candidates: Vec::new(),
            depth_calibration: None,
            color_intrinsics: None,
            tf: TfTree::default(),
            error: None,
        })
    }

    /// Colour images skipped so far because no depth image was within the tolerance.
    pub fn skipped(&self) -> u64 {
        self.pairer.skipped()
    }

    /// Colour images skipped so far because their time was before an earlier colour image's.
    pub fn skipped_backwards(&self) -> u64 {
        self.pairer.skipped_backwards()
    }

    /// The next frame (`index` counts from 0), `Ok(None)` at the end of the file. After a read
    /// error every frame that could be completed is returned first, then the error (once).
    pub fn next_frame(&mut self) -> IoResult<Option<Frame>> {
        loop {
            if let Some(f) = self.pairer.pop() {
                return Ok(Some(f));
            }
            let Some(messages) = self.messages.as_mut() else {
                return match self.error.take() {
                    Some(e) => Err(e),
                    None => Ok(None),
                };
            };
            match messages.next() {
                Some(Ok(msg)) => {
                    if let Err(e) = self.handle(&msg) {
                        // A bad message ends the stream like a damaged file: the frames that
                        // can be completed from what came before are still delivered first.
                        self.messages = None;
                        let _ = self.resolve(true);
                        self.error = Some(e);
                        continue;
                    }
                    self.resolve(false)?;
                }
                Some(Err(e)) => {
                    self.messages = None;
                    // The damage is the error to report; frames that can still be completed are.
                    let _ = self.resolve(true);
                    let (path, frames) = (self.path.clone(), self.pairer.completed());
                    self.error = Some(match e {
                        RecordError::Mcap(source) => IoError::Mcap { path, frames, source },
                        RecordError::Malformed(what) => IoError::McapRecord { path, frames, what },
                    });
                }
                None => {
                    self.messages = None;
                    self.check_streams()?;
                    self.resolve(true)?;
                }
            }
        }
    }

    fn channel_list(&self) -> String {
        let list: Vec<String> = self
            .channels
            .values()
            .map(|c| match (&c.kind, &c.first_encoding) {
                (Some(k), Some(e)) => format!("{} ({k:?}, {e})", c.topic),
                (Some(k), None) => format!("{} ({k:?})", c.topic),
                (None, _) => format!("{} (not a camera stream)", c.topic),
            })
            .collect();
        if list.is_empty() {
            "no channels".into()
        } else {
            list.join(", ")
        }
    }

    /// At the end of the file: the streams a frame needs must have been found.
    fn check_streams(&self) -> IoResult<()> {
        let missing = |what: &str, topic: &Option<String>| {
            let wanted = match topic {
                Some(t) => format!("topic {t:?}"),
                None => format!("{what} channel"),
            };
            Err(IoError::Missing {
                path: self.path.clone(),
                what: format!(
                    "no {what} stream: found no {wanted}; channels: {}",
                    self.channel_list()
                ),
            })
        };
        if self.color.is_none() {
            return missing("colour image", &self.opts.color_topic);
        }
        if self.depth.is_none() {
            return missing("depth image", &self.opts.depth_topic);
        }
        if !self.calib_chosen && (self.candidates.is_empty() || self.opts.calibration_topic.is_some()) {
            return missing("camera calibration", &self.opts.calibration_topic);
        }
        Ok(())
    }

    fn role_for(&mut self, id: u16, msg: &mcap::Message<'_>) -> Result<Role, IoError> {
        if let Some(r) = self.channels.get(&id).and_then(|c| c.role) {
            return Ok(r);
        }
        let topic = msg.channel.topic.clone();
        let kind = msg
            .channel
            .schema
            .as_ref()
            .and_then(|s| camera_msgs::classify(&s.name, &msg.channel.message_encoding));
        let mut info = ChannelInfo {
            topic: topic.clone(),
            kind,
            role: None,
            first_encoding: None,
        };
        let wants = |want: &Option<String>, chosen: bool| match want {
            Some(t) => *t == topic,
            None => !chosen,
        };
        let role = match kind {
            None => Role::Ignored,
            Some(ChannelKind::Tf) if topic == TF_STATIC => Role::Tf,
            Some(ChannelKind::Tf) => Role::Ignored,
            Some(ChannelKind::Calibration(_)) => match &self.opts.calibration_topic {
                Some(t) if *t == topic => {
                    self.calib_chosen = true;
                    Role::Calibration
                }
                // Which camera it describes is known once its message and the images are.
                _ => Role::Candidate,
            },
            Some(ChannelKind::Image(wire)) => {
                let m = camera_msgs::decode_image(wire, &msg.data)
                    .map_err(|e| IoError::message(&self.path, &topic, msg.log_time, e))?;
                let enc = m.encoding.clone();
                info.first_encoding = Some(enc.clone());
                let explicit_color = self.opts.color_topic.as_deref() == Some(topic.as_str());
                let explicit_depth = self.opts.depth_topic.as_deref() == Some(topic.as_str());
                let stream = Stream {
                    topic: topic.clone(),
                    frame_id: m.frame_id.clone(),
                };
                if explicit_color
                    || (camera_msgs::is_color_encoding(&enc)
                        && wants(&self.opts.color_topic, self.color.is_some())
                        && !explicit_depth)
                {
                    self.color = Some(stream);
                    Role::Color
                } else if explicit_depth
                    || (camera_msgs::is_depth_encoding(&enc)
                        && wants(&self.opts.depth_topic, self.depth.is_some()))
                {
                    self.depth = Some(stream);
                    Role::Depth
                } else {
                    Role::Ignored
                }
            }
        };
        info.role = Some(role);
        self.channels.insert(id, info);
        Ok(role)
    }

    fn handle(&mut self, msg: &mcap::Message<'_>) -> IoResult<()> {
        let id = msg.channel.id;
        let role = self.role_for(id, msg)?;
        let Some(kind) = self.channels.get(&id).and_then(|c| c.kind) else {
            return Ok(());
        };
        let topic = &msg.channel.topic;
        let path = self.path.clone();
        let err = |what: Box<dyn std::error::Error + Send + Sync>| {
            IoError::message(&path, topic, msg.log_time, what)
        };
        let at = |stamp: u64| if stamp == 0 { msg.log_time } else { stamp };
        match (role, kind) {
            (Role::Color, ChannelKind::Image(w)) => {
                let m = camera_msgs::decode_image(w, &msg.data).map_err(|e| err(e.into()))?;
                let img = camera_msgs::to_color(&m).map_err(|e| err(e.into()))?;
                self.pairer.push_color(at(m.stamp_ns), img);
            }
            (Role::Depth, ChannelKind::Image(w)) => {
                let m = camera_msgs::decode_image(w, &msg.data).map_err(|e| err(e.into()))?;
                let img = camera_msgs::to_depth_mm(&m).map_err(|e| err(e.into()))?;
                self.pairer.push_depth(at(m.stamp_ns), img);
            }
            (Role::Calibration | Role::DepthCalibration | Role::Candidate, ChannelKind::Calibration(w)) => {
                let m: CalibrationMsg =
                    camera_msgs::decode_calibration(w, &msg.data).map_err(|e| err(e.into()))?;
                let k = m.intrinsics().map_err(|e| err(e.into()))?;
                let t = at(m.stamp_ns);
                match role {
                    Role::Calibration => {
                        self.color_intrinsics = Some(k);
                        self.pairer.push_calibration(t, k);
                    }
                    Role::DepthCalibration => self.depth_calibration = Some((topic.clone(), k)),
                    _ => self.buffer_candidate(id, topic, m.frame_id, t, k),
                }
            }
            (Role::Tf, ChannelKind::Tf) => {
                for t in decode_tf_message(&msg.data).map_err(|e| err(e.into()))? {
                    self.tf.insert(&t).map_err(|e| err(e.into()))?;
                }
            }
            _ => {}
        }
        self.assign_calibrations(false, false);
        self.build_registration()
    }

    fn buffer_candidate(&mut self, id: u16, topic: &str, frame_id: String, t: u64, k: Intrinsics) {
        let c = match self.candidates.iter_mut().position(|c| c.id == id) {
            Some(i) => &mut self.candidates[i],
            None => {
                self.candidates.push(Candidate {
                    id,
                    topic: topic.to_string(),
                    frame_id,
                    messages: Vec::new(),
                });
                let last = self.candidates.len() - 1;
                &mut self.candidates[last]
            }
        };
        c.messages.push((t, k));
        if c.messages.len() > MAX_BUFFERED {
            // The first (for images before any calibration) and the latest are what count.
            c.messages.drain(1..c.messages.len() - MAX_BUFFERED / 2);
        }
    }

    /// The candidate that describes `stream`: of its frame, else (where a frame is not named)
    /// beside its topic.
    fn candidate_of(&self, stream: &Stream) -> Option<usize> {
        self.candidates.iter().position(|c| describes(c, stream))
    }

    /// Gives undecided calibration channels their roles once the images say which camera each
    /// describes. With `pick_first` (images have waited a while) the colour camera takes the
    /// first channel that is not the depth stream's when none matches; with `settle` (the stream
    /// ends, or images have waited as long as they may) depth without a calibration of its own
    /// counts as registered.
    fn assign_calibrations(&mut self, pick_first: bool, settle: bool) {
        // A named calibration topic is the colour camera's, and no other channel is.
        if !self.calib_chosen
            && self.opts.calibration_topic.is_none()
            && let Some(color) = self.color.clone()
        {
            let depth = self.depth.clone();
            let pick = self.candidate_of(&color).or_else(|| {
                pick_first
                    .then(|| {
                        self.candidates
                            .iter()
                            .position(|c| depth.as_ref().is_none_or(|d| !describes(c, d)))
                    })
                    .flatten()
            });
            if let Some(i) = pick {
                let c = self.candidates.remove(i);
                for &(t, k) in &c.messages {
                    self.pairer.push_calibration(t, k);
                }
                self.color_intrinsics = c.messages.last().map(|m| m.1);
                self.set_role(c.id, Role::Calibration);
                self.calib_chosen = true;
            }
        }
        if self.alignment != Alignment::Undecided {
            return;
        }
        let (Some(color), Some(depth)) = (&self.color, &self.depth) else {
            if settle {
                self.alignment = Alignment::Registered;
            }
            return;
        };
        if depth.frame_id.is_empty() || depth.frame_id == color.frame_id {
            self.alignment = Alignment::Registered;
            return;
        }
        let depth = depth.clone();
        match self.candidate_of(&depth) {
            Some(i) => {
                let c = self.candidates.remove(i);
                self.depth_calibration = c.messages.last().map(|m| (c.topic.clone(), m.1));
                self.set_role(c.id, Role::DepthCalibration);
                self.alignment = Alignment::OwnCamera { built: false };
            }
            None if settle => self.alignment = Alignment::Registered,
            None => {}
        }
    }

    fn set_role(&mut self, id: u16, role: Role) {
        if let Some(info) = self.channels.get_mut(&id) {
            info.role = Some(role);
        }
    }

    /// Registers an own-camera depth stream once both calibrations and the transform between
    /// the two frames are known.
    fn build_registration(&mut self) -> IoResult<()> {
        if self.alignment != (Alignment::OwnCamera { built: false }) {
            return Ok(());
        }
        let (Some(color), Some(depth), Some(color_k), Some((depth_topic, depth_k))) = (
            &self.color,
            &self.depth,
            self.color_intrinsics,
            self.depth_calibration.clone(),
        ) else {
            return Ok(());
        };
        let Ok(depth_to_color) = self.tf.between(&depth.frame_id, &color.frame_id) else {
            return Ok(());
        };
        let rig = RigCalibration {
            color: color_k,
            depth: depth_k,
            depth_to_color,
            // ROS depth images: 16UC1 in mm; 32FC1 in m, read as mm.
            depth_unit_m: 1e-3,
        };
        let registration = DepthRegistration::new(&rig).map_err(|source| IoError::Registration {
            path: self.path.clone(),
            context: format!(
                "the depth camera of {depth_topic} cannot be registered onto {}",
                color.topic
            ),
            source,
        })?;
        self.pairer.set_registration(registration);
        self.alignment = Alignment::OwnCamera { built: true };
        Ok(())
    }

    /// Why an own-camera depth stream cannot be registered yet, in words.
    fn unregistered(&self) -> String {
        let (color, depth) = match (&self.color, &self.depth) {
            (Some(c), Some(d)) => (c, d),
            _ => return "the streams are not known".into(),
        };
        let why = if self.color_intrinsics.is_none() {
            format!("no calibration of the colour camera ({})", color.frame_id)
        } else {
            match self.tf.between(&depth.frame_id, &color.frame_id) {
                Err(e) if self.tf.is_empty() => format!("no {TF_STATIC} transforms ({e})"),
                Err(e) => format!("{TF_STATIC}: {e}"),
                Ok(_) => "no calibration of the depth camera".into(),
            }
        };
        format!(
            "the depth of {} (frame {}) is not registered to the colour of {} (frame {}), and the recording does not say how: {why}; give the cameras' calibration file with --set source.calibration=FILE (sharpy_io::calibration); channels: {}",
            depth.topic,
            depth.frame_id,
            color.topic,
            color.frame_id,
            self.channel_list()
        )
    }

    /// Turns pending colour images into frames once their partners are known (or at `end`).
    fn resolve(&mut self, end: bool) -> IoResult<()> {
        let waited = self.pairer.pending() > UNDECIDED_IMAGES;
        let waited_long = self.pairer.pending() > crate::frame_pairing::MAX_PENDING;
        // Each message has had its turn in `handle`; only a forced decision is new here.
        if end || waited {
            self.assign_calibrations(true, end || waited_long);
            self.build_registration()?;
        }
        if self.alignment == Alignment::Undecided {
            return Ok(());
        }
        if self.alignment == (Alignment::OwnCamera { built: false }) {
            if end || waited_long {
                return Err(IoError::Missing {
                    path: self.path.clone(),
                    what: self.unregistered(),
                });
            }
            return Ok(());
        }
        self.pairer.resolve(end).map_err(|e| IoError::Missing {
            path: self.path.clone(),
            what: match e {
                PairError::NoCalibration { .. } => format!("{e}; channels: {}", self.channel_list()),
                PairError::Size { .. } | PairError::Intrinsics { .. } => e.to_string(),
            },
        })
    }
}
