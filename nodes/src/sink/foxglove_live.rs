//! The `foxglove_live` sink: the run, live, to the Foxglove app over the Foxglove SDK's WebSocket
//! server, on the same topics and messages as the MCAP recorder (`sharpy_io::foxglove_msgs`).
//!
//! The pipeline never waits for a viewer: a message is only encoded for channels a client has
//! subscribed to, and a viewer that cannot keep up loses its oldest queued messages (the SDK's
//! per-client backlog), never a frame of the run.

use foxglove::schemas::{CameraCalibration, FrameTransforms, RawImage, SceneUpdate};
use foxglove::{Channel, Context, WebSocketServerHandle};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{PerSide, Side};
use sharpy_io::MeshTopology;
use sharpy_io::foxglove_msgs::{self as fx, topics};
use sharpy_messages::{Frame, HandStates, Uncertainties};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::sync::Arc;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const STATES: Port<HandStates> = Port::new("states");
const UNCERTAINTY: Port<Uncertainties> = Port::new("uncertainty");

/// Registers the `foxglove_live` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `foxglove_live` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "foxglove_live",
        "live view in the Foxglove app (WebSocket server, the MCAP writer's topics); open ws://HOST:PORT",
        |ctx, params| Ok(Box::new(LiveSink::build(ctx, params)?)),
    )
    .input(FRAME.required("the frame (images, intrinsics, ground truth)"))
    .input(STATES.optional("tracked hands (camera-frame mesh vertices)"))
    .input(UNCERTAINTY.optional("per-segment verdicts that colour the mesh"))
    .params(LiveConfig::specs())
    .param(crate::model::model_param())
}

sharpy_runtime::node_config! {
    /// The `foxglove_live` node's parameters (and the shared `model`).
    pub struct LiveConfig {
        /// address to listen on: 127.0.0.1 serves this machine only; 0.0.0.0 serves every network the machine is on, to anyone who connects (no authentication)
        host: String = "127.0.0.1".to_string() => text(),
        /// TCP port (0: any free port, reported in the run's summary)
        port: usize = 8765 => count(0, 65535, "port"),
    }
}

/// The channels of one live session, one per topic of `foxglove_msgs::topics`.
struct Channels {
    color: Channel<RawImage>,
    depth: Channel<RawImage>,
    calibration: Channel<CameraCalibration>,
    mesh: Channel<SceneUpdate>,
    keypoints: Channel<SceneUpdate>,
    gt_keypoints: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Self {
        Self {
            color: ctx.channel_builder(topics::COLOR).build(),
            depth: ctx.channel_builder(topics::DEPTH).build(),
            calibration: ctx.channel_builder(topics::CALIBRATION).build(),
            mesh: ctx.channel_builder(topics::MESH).build(),
            keypoints: ctx.channel_builder(topics::KEYPOINTS).build(),
            gt_keypoints: ctx.channel_builder(topics::GT_KEYPOINTS).build(),
            tf: ctx.channel_builder(topics::TF).build(),
        }
    }
}

/// Serves the run to Foxglove viewers while it runs.
pub struct LiveSink {
    host: String,
    port: u16,
    topology: PerSide<MeshTopology>,
    /// The server, its channels and their context (the server holds the context weakly: it
    /// lives as long as the sink).
    server: Option<(WebSocketServerHandle, Channels, Arc<Context>)>,
    /// The port the server listened on (kept for the summary after `finish`).
    bound: Option<u16>,
    frames_sent: u64,
}

impl LiveSink {
    /// Loads the mesh topology of both sides; the server starts in `start`.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let topology = crate::model::load_topology(ctx, params)?;
        let c = LiveConfig::from_params(params)?;
        let port = u16::try_from(c.port)
            .map_err(|_| BuildError::param("port", format!("{} is not a TCP port", c.port)))?;
        if c.host.trim().is_empty() {
            return Err(BuildError::param(
                "host",
                "empty address (127.0.0.1 serves this machine only)",
            ));
        }
        Ok(Self {
            host: c.host,
            port,
            topology,
            server: None,
            bound: None,
            frames_sent: 0,
        })
    }

    /// The port the server listens on once started (the one asked for, or the free one found
    /// for port 0).
    pub fn port(&self) -> Option<u16> {
        self.bound
    }
}

impl Node for LiveSink {
    fn start(&mut self) -> Result<(), NodeError> {
        // A context of its own: two live sinks, or a live sink beside other SDK users in the
        // process, never see each other's channels.
        let ctx = Context::new();
        let channels = Channels::new(&ctx);
        let handle = ctx
            .websocket_server()
            .name("sharpy")
            .bind(self.host.clone(), self.port)
            .start_blocking()
            .map_err(|e| {
                NodeError::with_context(format_args!("cannot listen on {}:{}", self.host, self.port), e)
            })?;
        self.bound = Some(handle.port());
        self.server = Some((handle, channels, ctx));
        Ok(())
    }

    fn process(&mut self, _: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let states = inputs.get(STATES)?;
        let unc = inputs.get(UNCERTAINTY)?;
        let Some((_, ch, _)) = &self.server else {
            return Err("the live view was not started".into());
        };
        let t = frame.timestamp_ns;
        // Only what a viewer subscribed to is built: without one a frame costs nothing.
        if ch.color.has_sinks() {
            ch.color.log_with_time(&fx::color_image(frame), t);
        }
        if ch.depth.has_sinks() {
            ch.depth.log_with_time(&fx::depth_image(frame), t);
        }
        if ch.calibration.has_sinks() {
            ch.calibration
                .log_with_time(&fx::calibration(t, &frame.intrinsics), t);
        }
        if ch.tf.has_sinks() || ch.mesh.has_sinks() || ch.keypoints.has_sinks() {
            let meshes = &self.topology;
            let scene = fx::hand_scene(t, states, unc, &|side: Side| Some(&meshes[side]));
            ch.tf.log_with_time(&scene.transforms, t);
            ch.mesh.log_with_time(&scene.meshes, t);
            ch.keypoints.log_with_time(&scene.keypoints, t);
        }
        if ch.gt_keypoints.has_sinks()
            && let Some(gt) = fx::ground_truth_keypoints(frame)
        {
            ch.gt_keypoints.log_with_time(&gt, t);
        }
        self.frames_sent += 1;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some((handle, ..)) = self.server.take() {
            handle.stop().wait_blocking();
        }
        Ok(())
    }

    fn summary(&self) -> Option<String> {
        self.bound
            .map(|port| format!("served {} frames on ws://{}:{port}", self.frames_sent, self.host))
    }
}
