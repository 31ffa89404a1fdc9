//! Streams RGB-D frames out of an MCAP file written by any tool — the `mcap_reader` source.
//! Messages are read incrementally (no summary section needed), so a truncated file still
//! yields every frame before the damage, then a clear error.
//!
//! Channels: foxglove.RawImage / foxglove.CameraCalibration (protobuf or JSON) and ROS 2
//! sensor_msgs/msg/Image / CameraInfo (CDR). Without explicit topics the first image channel
//! whose first message has a colour encoding is the colour stream, the first with a depth
//! encoding the depth stream, the first calibration channel the intrinsics. Each colour image is
//! paired with the depth image nearest in time (within a tolerance; colour images without one are
//! skipped and counted) and the latest calibration at or before it (or the first one, when the
//! calibration comes after the first images).

use crate::camera_msgs::{self, CalibrationMsg, ChannelKind};
use crate::error::{IoError, IoResult};
use crate::mcap_records::{Messages, RecordError};
use sharpy_geometry::{Image, Intrinsics};
use sharpy_messages::Frame;
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// The longest MCAP record (and chunk, compressed or not) read, bytes: a 4K RGB image is 25 MB.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// Colour images waiting for their depth partner beyond this count are resolved with what has
/// been seen (bounds memory when one stream lags or stops).
const MAX_PENDING: usize = 64;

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
    pending: VecDeque<(u64, Image<[u8; 3]>)>,
    depths: VecDeque<(u64, Image<u16>)>,
    calibs: Vec<(u64, Intrinsics)>,
    max_color_t: Option<u64>,
    max_depth_t: Option<u64>,
    max_calib_t: Option<u64>,
    ready: VecDeque<Frame>,
    frames: u64,
    skipped: u64,
    /// Colour images skipped because their time was before an earlier one's.
    backwards: u64,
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
            opts,
            channels: BTreeMap::new(),
            color_chosen: false,
            depth_chosen: false,
            calib_chosen: false,
            pending: VecDeque::new(),
            depths: VecDeque::new(),
            calibs: Vec::new(),
            max_color_t: None,
            max_depth_t: None,
            max_calib_t: None,
            ready: VecDeque::new(),
            frames: 0,
            skipped: 0,
            backwards: 0,
            error: None,
        })
    }

    /// Colour images skipped so far because no depth image was within the tolerance.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Colour images skipped so far because their time was before an earlier colour image's.
    pub fn skipped_backwards(&self) -> u64 {
        self.backwards
    }

    /// The next frame (`index` counts from 0), `Ok(None)` at the end of the file. After a read
    /// error every frame that could be completed is returned first, then the error (once).
    pub fn next_frame(&mut self) -> IoResult<Option<Frame>> {
        loop {
            if let Some(mut f) = self.ready.pop_front() {
                f.index = self.frames;
                self.frames += 1;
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
                    let (path, frames) = (self.path.clone(), self.frames + self.ready.len() as u64);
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
                let t = at(m.stamp_ns);
                // A colour image stamped before one already read (a clock jump, a spliced
                // recording) would run the tracker's time backwards: skipped and counted.
                if self.max_color_t.is_some_and(|x| t < x) {
                    self.backwards += 1;
                    return Ok(());
                }
                self.max_color_t = Some(t);
                self.pending.push_back((t, img));
            }
            (Role::Depth, ChannelKind::Image(w)) => {
                let m = camera_msgs::decode_image(w, &msg.data)
                    .map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let img = camera_msgs::to_depth_mm(&m).map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let t = at(m.stamp_ns);
                self.max_depth_t = Some(self.max_depth_t.map_or(t, |x| x.max(t)));
                self.depths.push_back((t, img));
            }
            (Role::Calibration, ChannelKind::Calibration(w)) => {
                let m: CalibrationMsg = camera_msgs::decode_calibration(w, &msg.data)
                    .map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let k = m.intrinsics().map_err(|e| self.msg_err(topic, msg.log_time, e))?;
                let t = at(m.stamp_ns);
                self.max_calib_t = Some(self.max_calib_t.map_or(t, |x| x.max(t)));
                self.calibs.push((t, k));
                // Only the latest calibration at or before a pending image matters, and the
                // first one (for images before any calibration): keep the list short.
                if self.calibs.len() > 2 * MAX_PENDING {
                    let oldest_needed = self.pending.front().map_or(t, |p| p.0);
                    let keep_from = self
                        .calibs
                        .iter()
                        .rposition(|c| c.0 <= oldest_needed)
                        .unwrap_or(0);
                    self.calibs.drain(1..keep_from.max(1));
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Turns pending colour images into frames once their partners are known (or at `end`).
    fn resolve(&mut self, end: bool) -> IoResult<()> {
        while let Some(&(tc, _)) = self.pending.front() {
            let forced = end || self.pending.len() > MAX_PENDING;
            let depth_known = self.max_depth_t.is_some_and(|t| t >= tc);
            let calib_known = self.max_calib_t.is_some_and(|t| t >= tc)
                || (!self.calibs.is_empty() && self.max_color_t.is_some_and(|t| t > tc));
            if !(forced || (depth_known && calib_known)) {
                break;
            }
            let Some((tc, color)) = self.pending.pop_front() else {
                break;
            };
            let tol = self.opts.tolerance_ns;
            let best = self
                .depths
                .iter()
                .filter(|(td, _)| td.abs_diff(tc) <= tol)
                .min_by_key(|(td, _)| td.abs_diff(tc));
            let Some((_, depth)) = best else {
                self.skipped += 1;
                continue;
            };
            let depth = depth.clone();
            let intrinsics = match self
                .calibs
                .iter()
                .rev()
                .find(|c| c.0 <= tc)
                .or(self.calibs.first())
            {
                Some(&(_, k)) => k,
                None => {
                    return Err(IoError::Missing {
                        path: self.path.clone(),
                        what: format!(
                            "no camera calibration for the colour image at {tc} ns; channels: {}",
                            self.channel_list()
                        ),
                    });
                }
            };
            let what = |w: u32, h: u32, name: &str| IoError::Missing {
                path: self.path.clone(),
                what: format!(
                    "frame {} (colour at {tc} ns): {name} is {w}×{h} but the calibration says {}×{}",
                    self.frames + self.ready.len() as u64,
                    intrinsics.width,
                    intrinsics.height
                ),
            };
            if color.size() != (intrinsics.width, intrinsics.height) {
                return Err(what(color.width(), color.height(), "the colour image"));
            }
            if depth.size() != color.size() {
                return Err(what(
                    depth.width(),
                    depth.height(),
                    "the depth image (must be registered to colour)",
                ));
            }
            // Depth images too old for any later colour image are no longer needed.
            while self.depths.front().is_some_and(|d| d.0.saturating_add(tol) < tc) && self.depths.len() > 1 {
                self.depths.pop_front();
            }
            self.ready.push_back(Frame {
                index: 0,
                timestamp_ns: tc,
                intrinsics,
                color,
                depth,
                ground_truth: None,
            });
        }
        Ok(())
    }
}
