//! The `ros2_subscribe` source: RGB-D frames live from a ROS 2 camera driver over rmw_zenoh
//! (ROS 2's zenoh middleware), so a RealSense or Azure Kinect driver feeds the tracker directly.
//!
//! rmw_zenoh publishes topic `/NAME` of type `PKG/msg/TYPE` on the key expression
//! `DOMAIN/NAME/PKG::msg::dds_::TYPE_/HASH` (the topic without its leading `/`, the DDS type
//! name, the type's RIHS01 hash), the message in CDR. This node subscribes to the colour image,
//! the registered depth image and the colour camera's CameraInfo (`sensor_msgs/msg/Image` and
//! `CameraInfo`), with `*` for the hash, and pairs them by their header stamps
//! ([`sharpy_io::frame_pairing`]). A tracker slower than the camera drops messages rather than
//! holding the driver back (counted): live frames are worth nothing late.

use super::{Endpoints, SessionConfig, close_session};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::FramePairer;
use sharpy_io::camera_msgs::{self, CameraMsgError, Wire};
use sharpy_messages::Frame;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};
use zenoh::Wait;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");

/// The DDS type names rmw_zenoh puts in its key expressions.
pub const IMAGE_TYPE: &str = "sensor_msgs::msg::dds_::Image_";
/// See [`IMAGE_TYPE`].
pub const CAMERA_INFO_TYPE: &str = "sensor_msgs::msg::dds_::CameraInfo_";

/// Messages received and not yet read, over the three topics: about ten frames.
const QUEUE: usize = 32;

/// Registers the `ros2_subscribe` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `ros2_subscribe` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "ros2_subscribe",
        "RGB-D frames live from a ROS 2 camera over rmw_zenoh (sensor_msgs Image + CameraInfo in CDR)",
        |ctx, params| Ok(Box::new(Ros2Source::build(ctx, params)?)),
    )
    .output(FRAME.output("colour paired with the nearest depth image, intrinsics from CameraInfo"))
    .params(Ros2Config::specs())
    .params(SessionConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `ros2_subscribe` node's own parameters (beside [`super::SessionConfig`]).
    pub struct Ros2Config {
        /// ROS_DOMAIN_ID of the camera's ROS 2 graph
        domain_id: i64 = 0 => int(0, 232, ""),
        /// colour image topic (rgb8, bgr8, rgba8 or bgra8)
        color_topic: String = "/camera/camera/color/image_raw".to_string() => text(),
        /// depth image topic, registered to colour (16UC1 in mm, or 32FC1 in m), or the depth camera's own with `calibration`
        depth_topic: String = "/camera/camera/aligned_depth_to_color/image_raw".to_string() => text(),
        /// the colour camera's CameraInfo topic
        info_topic: String = "/camera/camera/color/camera_info".to_string() => text(),
        /// largest colour–depth stamp difference of a pair; colour images without a partner are skipped
        tolerance: f64 = 20.0 => float(0.0, 10_000.0, "ms"),
        /// a calibration.json (sharpy_io::calibration) when the depth topic is the depth camera's own, not aligned to colour (e.g. /camera/camera/depth/image_rect_raw): it is registered as frames are paired; empty = aligned already
        calibration: String = String::new() => path(),
        /// frames to deliver, then end (0: until the camera goes silent)
        frames: i64 = 0 => int(0, i64::MAX, ""),
        /// how long to wait for the camera's first message
        start_timeout_s: f64 = 60.0 => float(0.1, 3600.0, "s"),
        /// a camera silent this long has stopped: the stream ends here
        timeout_s: f64 = 5.0 => float(0.1, 3600.0, "s"),
    }
}

/// Which of the three topics a message came on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stream {
    Color,
    Depth,
    Info,
}

/// The rmw_zenoh key expression of `topic` (any type hash).
fn key_expr(domain: i64, topic: &str, type_name: &str) -> String {
    format!("{domain}/{}/{type_name}/*", topic.trim_matches('/'))
}

/// Checks a ROS 2 topic name: absolute, no empty or wildcard segments.
fn check_topic(param: &str, topic: &str) -> Result<(), BuildError> {
    let name = topic.strip_prefix('/').unwrap_or("");
    let ok = !name.is_empty()
        && name.split('/').all(|s| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '~')
        });
    if ok {
        Ok(())
    } else {
        Err(BuildError::param(
            param,
            format!(
                "{topic:?} is not a ROS 2 topic name; write it in full, e.g. /camera/camera/color/image_raw"
            ),
        ))
    }
}

/// The open session, its subscribers, and where their messages arrive.
struct Link {
    session: zenoh::Session,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    rx: Receiver<(Stream, Vec<u8>)>,
}

/// Delivers the camera's frames as they arrive.
pub struct Ros2Source {
    endpoints: Endpoints,
    /// (stream, key expression, topic) of the three subscriptions.
    topics: [(Stream, String, String); 3],
    frames_wanted: u64,
    start_timeout: Duration,
    timeout: Duration,
    pairer: FramePairer,
    link: Option<Link>,
    /// Messages the subscribers dropped because the queue was full.
    dropped: Arc<AtomicU64>,
    /// When the first message arrived: unstamped messages are timed from here.
    first_arrival: Option<Instant>,
    received: u64,
    /// Why the stream ended before `frames`, when the camera went silent.
    silent: Option<String>,
    ended: bool,
}

impl Ros2Source {
    /// Checks the parameters; the session opens in `start`.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = Ros2Config::from_params(params)?;
        check_topic("color_topic", &c.color_topic)?;
        check_topic("depth_topic", &c.depth_topic)?;
        check_topic("info_topic", &c.info_topic)?;
        if c.color_topic == c.depth_topic {
            return Err(BuildError::param(
                "depth_topic",
                format!(
                    "{:?} is also the colour topic; give the registered depth image's topic",
                    c.depth_topic
                ),
            ));
        }
        let d = c.domain_id;
        Ok(Self {
            endpoints: Endpoints::from_params(params)?,
            topics: [
                (
                    Stream::Color,
                    key_expr(d, &c.color_topic, IMAGE_TYPE),
                    c.color_topic,
                ),
                (
                    Stream::Depth,
                    key_expr(d, &c.depth_topic, IMAGE_TYPE),
                    c.depth_topic,
                ),
                (
                    Stream::Info,
                    key_expr(d, &c.info_topic, CAMERA_INFO_TYPE),
                    c.info_topic,
                ),
            ],
            frames_wanted: c.frames as u64,
            start_timeout: Duration::from_secs_f64(c.start_timeout_s),
            timeout: Duration::from_secs_f64(c.timeout_s),
            pairer: match crate::source::depth_registration(ctx, &c.calibration)? {
                Some(r) => FramePairer::new((c.tolerance * 1e6).round() as u64).with_registration(r),
                None => FramePairer::new((c.tolerance * 1e6).round() as u64),
            },
            link: None,
            dropped: Arc::new(AtomicU64::new(0)),
            first_arrival: None,
            received: 0,
            silent: None,
            ended: false,
        })
    }

    fn topic(&self, s: Stream) -> &str {
        self.topics.iter().find(|t| t.0 == s).map_or("", |t| t.2.as_str())
    }

    /// Decodes one message into the pairer.
    fn file(&mut self, stream: Stream, bytes: &[u8]) -> Result<(), NodeError> {
        let at = self.first_arrival.get_or_insert_with(Instant::now);
        let arrival = at.elapsed().as_nanos() as u64;
        let when = |stamp: u64| if stamp == 0 { arrival } else { stamp };
        let err = |e: CameraMsgError| NodeError::with_context(self.topic(stream), e);
        match stream {
            Stream::Color | Stream::Depth => {
                let m = camera_msgs::decode_image(Wire::Ros2Cdr, bytes).map_err(err)?;
                if stream == Stream::Color {
                    let img = camera_msgs::to_color(&m).map_err(err)?;
                    self.pairer.push_color(when(m.stamp_ns), img);
                } else {
                    let img = camera_msgs::to_depth_mm(&m).map_err(err)?;
                    self.pairer.push_depth(when(m.stamp_ns), img);
                }
            }
            Stream::Info => {
                let m = camera_msgs::decode_calibration(Wire::Ros2Cdr, bytes).map_err(err)?;
                let k = m.intrinsics().map_err(err)?;
                self.pairer.push_calibration(when(m.stamp_ns), k);
            }
        }
        self.received += 1;
        Ok(())
    }

    /// Receives until a frame is complete; `None` when the camera has gone silent (what was
    /// still waiting is then paired with what has been seen).
    fn next_frame(&mut self) -> Result<Option<Frame>, NodeError> {
        loop {
            if let Some(f) = self.pairer.pop() {
                return Ok(Some(f));
            }
            if self.ended {
                return Ok(None);
            }
            let Some(link) = &self.link else {
                return Err("the zenoh session was not opened".into());
            };
            let wait = if self.received == 0 {
                self.start_timeout
            } else {
                self.timeout
            };
            match link.rx.recv_timeout(wait) {
                Ok((stream, bytes)) => {
                    self.file(stream, &bytes)?;
                    self.pairer.resolve(false).map_err(NodeError::from_error)?;
                }
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                    let keys: Vec<&str> = self.topics.iter().map(|t| t.1.as_str()).collect();
                    self.silent = Some(if self.received == 0 {
                        format!(
                            "nothing arrived on {} within {:.1} s (is the camera driver running with RMW_IMPLEMENTATION=rmw_zenoh_cpp, and connected to this endpoint?)",
                            keys.join(", "),
                            wait.as_secs_f64()
                        )
                    } else {
                        format!(
                            "the camera went silent after {} messages (nothing for {:.1} s)",
                            self.received,
                            wait.as_secs_f64()
                        )
                    });
                    self.ended = true;
                    self.pairer.resolve(true).map_err(NodeError::from_error)?;
                }
            }
        }
    }
}

/// A subscriber callback's end: queue the message, or count it dropped when the tracker is behind.
fn forward(tx: &SyncSender<(Stream, Vec<u8>)>, dropped: &AtomicU64, stream: Stream, bytes: Vec<u8>) {
    match tx.try_send((stream, bytes)) {
        Ok(()) | Err(TrySendError::Disconnected(_)) => {}
        Err(TrySendError::Full(_)) => {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Node for Ros2Source {
    fn start(&mut self) -> Result<(), NodeError> {
        let session = self.endpoints.open().map_err(NodeError::from_error)?;
        let (tx, rx) = sync_channel(QUEUE);
        let mut subscribers = Vec::new();
        for (stream, key, _) in &self.topics {
            let (tx, dropped, stream) = (tx.clone(), Arc::clone(&self.dropped), *stream);
            let sub = session
                .declare_subscriber(key.as_str())
                .callback(move |sample| {
                    forward(&tx, &dropped, stream, sample.payload().to_bytes().into_owned())
                })
                .wait()
                .map_err(|e| NodeError::new(format!("cannot subscribe to {key}: {e}")))?;
            subscribers.push(sub);
        }
        self.link = Some(Link {
            session,
            subscribers,
            rx,
        });
        Ok(())
    }

    fn process(&mut self, _: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        if self.frames_wanted > 0 && self.pairer.delivered() >= self.frames_wanted {
            return Ok(Flow::EndOfStream);
        }
        match self.next_frame()? {
            Some(frame) => {
                outputs.put(FRAME, frame)?;
                Ok(Flow::Continue)
            }
            None => Ok(Flow::EndOfStream),
        }
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some(link) = self.link.take() {
            drop(link.subscribers);
            close_session(link.session)?;
        }
        Ok(())
    }

    fn warnings(&self) -> u64 {
        let never_heard = self.received == 0 && self.silent.is_some();
        self.pairer.skipped()
            + self.pairer.skipped_backwards()
            + self.dropped.load(Ordering::Relaxed)
            + u64::from(never_heard)
    }

    fn summary(&self) -> Option<String> {
        let mut s = format!(
            "received {} messages from the camera on {}, delivered {} frames",
            self.received,
            self.topic(Stream::Color),
            self.pairer.delivered()
        );
        let dropped = self.dropped.load(Ordering::Relaxed);
        if dropped > 0 {
            s += &format!("; warning: {dropped} messages dropped while the tracker was behind the camera");
        }
        if self.pairer.skipped() > 0 {
            s += &format!(
                "; warning: {} colour images skipped: no depth image within the tolerance",
                self.pairer.skipped()
            );
        }
        if self.pairer.skipped_backwards() > 0 {
            s += &format!(
                "; warning: {} colour images skipped: stamped before the one delivered before them",
                self.pairer.skipped_backwards()
            );
        }
        if let Some(why) = &self.silent {
            s += &format!("; stream ended: {why}");
        }
        Some(s)
    }
}
