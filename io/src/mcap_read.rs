//! Streams RGB-D frames out of an MCAP file written by any tool — the `mcap_reader` source.
//! Messages are read incrementally (no summary section needed), so a truncated file still
//! yields every frame before the damage, then a clear error.
//!
//! Channels: foxglove.RawImage / foxglove.CameraCalibration (protobuf or JSON) and ROS 2
//! sensor_msgs/msg/Image / CameraInfo (CDR). Without explicit topics the first image channel
//! whose first message has a colour encoding is the colour stream, the first with a depth
//! encoding the depth stream, the first calibration channel the intrinsics. The streams are paired
//! into frames by [`crate::frame_pairing`].

use crate::camera_msgs::{self, CalibrationMsg, ChannelKind};
use crate::error::{IoError, IoResult};
use crate::frame_pairing::{FramePairer, PairError};
use crate::mcap_records::{Messages, RecordError};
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
    /// Depth from a depth camera of its own, registered onto the colour grid (a recording whose
    /// depth is not aligned to colour); `None`: depth already registered.
    pub registration: Option<crate::calibration::DepthRegistration>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Color,
    Depth,
    Calibration,
    Ignored,
}

struct ChannelInfo {
    topic: String,
    kind: Option<ChannelKind>,
    role: Option<Role>,
    first_encoding: Option<String>,
}

/// Reads frames from one MCAP file, in file order.
pub struct McapFrameReader {
    path: PathBuf,
    messages: Option<Messages<BufReader<File>>>,
    opts: McapReadOptions,
    channels: BTreeMap<u16, ChannelInfo>,
    color_chosen: bool,
    depth_chosen: bool,
    calib_chosen: bool,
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
        Ok(Self {
            messages: Some(Messages::new(BufReader::new(file), options)),
            path,
            pairer: match opts.registration.clone() {
                Some(r) => FramePairer::new(opts.tolerance_ns).with_registration(r),
                None => FramePairer::new(opts.tolerance_ns),
            },
            opts,
            channels: BTreeMap::new(),
            color_chosen: false,
            depth_chosen: false,
            calib_chosen: false,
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
                    self.resolve(true)?;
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

    fn msg_err(&self, topic: &str, log_time: u64, what: impl Into<String>) -> IoError {
        IoError::Message {
            path: self.path.clone(),
            topic: topic.to_string(),
            log_time,
            what: what.into(),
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
        if !self.color_chosen {
            return missing("colour image", &self.opts.color_topic);
        }
        if !self.depth_chosen {
            return missing("depth image", &self.opts.depth_topic);
        }
        if !self.calib_chosen {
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
            Some(ChannelKind::Calibration(_)) => {
                if wants(&self.opts.calibration_topic, self.calib_chosen) {
                    self.calib_chosen = true;
                    Role::Calibration
                } else {
                    Role::Ignored
                }
            }
            Some(ChannelKind::Image(wire)) => {
                let m = camera_msgs::decode_image(wire, &msg.data)
                    .map_err(|e| self.msg_err(&topic, msg.log_time, e))?;
                let enc = m.encoding.clone();
                info.first_encoding = Some(enc.clone());
                let explicit_color = self.opts.color_topic.as_deref() == Some(topic.as_str());
                let explicit_depth = self.opts.depth_topic.as_deref() == Some(topic.as_str());
                if explicit_color
                    || (camera_msgs::is_color_encoding(&enc)
                        && wants(&self.opts.color_topic, self.color_chosen)
                        && !explicit_depth)
                {
                    self.color_chosen = true;
                    Role::Color
                } else if explicit_depth
                    || (camera_msgs::is_depth_encoding(&enc)
                        && wants(&self.opts.depth_topic, self.depth_chosen))
                {
                    self.depth_chosen = true;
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
        let at = |stamp: u64| if stamp == 0 { msg.log_time } else { stamp };
        match (role, kind) {
            (Role::Color, ChannelKind::Image(w)) => {
                let m = camera_msgs::decode_image(w, &msg.data)
                    .map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let img = camera_msgs::to_color(&m).map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                self.pairer.push_color(at(m.stamp_ns), img);
            }
            (Role::Depth, ChannelKind::Image(w)) => {
                let m = camera_msgs::decode_image(w, &msg.data)
                    .map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let img = camera_msgs::to_depth_mm(&m).map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                self.pairer.push_depth(at(m.stamp_ns), img);
            }
            (Role::Calibration, ChannelKind::Calibration(w)) => {
                let m: CalibrationMsg = camera_msgs::decode_calibration(w, &msg.data)
                    .map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let k = m.intrinsics().map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                self.pairer.push_calibration(at(m.stamp_ns), k);
            }
            _ => {}
        }
        Ok(())
    }

    /// Turns pending colour images into frames once their partners are known (or at `end`).
    fn resolve(&mut self, end: bool) -> IoResult<()> {
        self.pairer.resolve(end).map_err(|e| IoError::Missing {
            path: self.path.clone(),
            what: match e {
                PairError::NoCalibration { .. } => format!("{e}; channels: {}", self.channel_list()),
                PairError::Size { .. } => e.to_string(),
            },
        })
    }
}
