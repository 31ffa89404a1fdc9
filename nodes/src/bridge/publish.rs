//! The `zenoh_publish` sink: each frame's messages on its inputs, in the wire encoding, to a
//! `zenoh_subscribe` source in another process (see the module docs of `bridge`).

use super::{Carried, END, Endpoints, LinkConfig, LinkParams, PortVisitor, SessionConfig};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_messages::Frame;
use sharpy_messages::wire;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params,
};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

/// Registers the `zenoh_publish` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `zenoh_publish` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    super::with_inputs(NodeKind::new(
        "zenoh_publish",
        "sends its inputs over zenoh (KEY/PORT, the wire encoding) to a zenoh_subscribe in another process or on another machine",
        |ctx, params| Ok(Box::new(Publisher::build(ctx, params)?)),
    ))
    .params(LinkConfig::specs())
    .params(SessionConfig::specs())
    .params(PublishConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `zenoh_publish` node's own parameters (beside [`super::LinkConfig`]).
    pub struct PublishConfig {
        /// how long the first frame waits for a subscriber to appear (frames sent before one listens would be lost)
        wait_for_subscriber_s: f64 = 30.0 => float(0.0, 3600.0, "s"),
    }
}

/// Sends the listed inputs of each frame.
pub struct Publisher {
    endpoints: Endpoints,
    key: String,
    ports: Vec<&'static str>,
    wait_for_subscriber: Duration,
    session: Option<(
        zenoh::Session,
        Vec<zenoh::pubsub::Publisher<'static>>,
        zenoh::pubsub::Publisher<'static>,
    )>,
    frames: u64,
    bytes: u64,
    empty: u64,
}

impl Publisher {
    /// Checks the parameters; the session opens in `start`.
    pub fn build(_: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = PublishConfig::from_params(params)?;
        let LinkParams {
            key,
            ports,
            endpoints,
        } = LinkParams::from_params(params)?;
        Ok(Self {
            endpoints,
            key,
            ports,
            wait_for_subscriber: Duration::from_secs_f64(c.wait_for_subscriber_s),
            session: None,
            frames: 0,
            bytes: 0,
            empty: 0,
        })
    }

    /// The encoded message of `port` this frame: the input's, or an empty one of its type.
    fn encode_port(&mut self, port: &str, ctx: &FrameContext, inputs: &Inputs) -> Result<Vec<u8>, NodeError> {
        let frame = inputs.get::<Frame>("frame")?;
        let encode = Encode {
            inputs,
            frame: ctx.frame,
            stamp_ns: frame.map_or(0, |f| f.timestamp_ns),
            empty: &mut self.empty,
        };
        super::visit_port(port, encode).unwrap_or_else(|| Err(NodeError::new(format!("no port {port:?}"))))
    }
}

/// Encodes one port's message of a frame (an empty one, counted, when the input holds none).
struct Encode<'a> {
    inputs: &'a Inputs,
    frame: u64,
    stamp_ns: u64,
    empty: &'a mut u64,
}

impl PortVisitor for Encode<'_> {
    type Out = Result<Vec<u8>, NodeError>;
    fn visit<T: Carried>(self, port: &'static str) -> Self::Out {
        Ok(match self.inputs.get::<T>(port)? {
            Some(m) => wire::encode(m, self.frame, self.stamp_ns),
            None => {
                *self.empty += 1;
                wire::encode(&T::empty(self.frame), self.frame, self.stamp_ns)
            }
        })
    }
}

impl Node for Publisher {
    fn start(&mut self) -> Result<(), NodeError> {
        let session = self.endpoints.open().map_err(NodeError::from_error)?;
        let declare = |suffix: &str| {
            session
                .declare_publisher(format!("{}/{suffix}", self.key))
                // Reliable and in order: a slow subscriber slows the pipeline down rather than
                // losing frames it will count as gaps.
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(|e| NodeError::new(format!("cannot publish on {}/{suffix}: {e}", self.key)))
        };
        let publishers = self
            .ports
            .iter()
            .map(|p| declare(p))
            .collect::<Result<Vec<_>, _>>()?;
        let end = declare(END)?;
        // Frames sent before a subscriber matches would be lost: wait for one first.
        let deadline = Instant::now() + self.wait_for_subscriber;
        while !publishers[0].matching_status().wait().is_ok_and(|m| m.matching()) {
            if Instant::now() >= deadline {
                return Err(NodeError::new(format!(
                    "no subscriber to {}/{} within {:.0} s (is the zenoh_subscribe side running and reachable on {:?} / {:?}?)",
                    self.key,
                    self.ports[0],
                    self.wait_for_subscriber.as_secs_f64(),
                    self.endpoints.connect,
                    self.endpoints.listen
                )));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.session = Some((session, publishers, end));
        Ok(())
    }

    fn process(&mut self, ctx: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let ports = self.ports.clone();
        let mut payloads = Vec::with_capacity(ports.len());
        for p in &ports {
            payloads.push(self.encode_port(p, ctx, inputs)?);
        }
        let Some((_, publishers, _)) = &self.session else {
            return Err("the zenoh session was not opened".into());
        };
        for ((port, publisher), bytes) in ports.iter().zip(publishers).zip(payloads) {
            self.bytes += bytes.len() as u64;
            publisher
                .put(bytes)
                .wait()
                .map_err(|e| NodeError::new(format!("sending {}/{port}: {e}", self.key)))?;
        }
        self.frames += 1;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        let Some((session, publishers, end)) = self.session.take() else {
            return Ok(());
        };
        // The end message says how many frames were sent, so the subscriber ends cleanly and can
        // tell an end from a publisher that went silent.
        let sent = end.put(self.frames.to_le_bytes().to_vec()).wait();
        drop(publishers);
        drop(end);
        let closed = super::close_session(session);
        sent.map_err(|e| NodeError::new(format!("sending {}/{END}: {e}", self.key)))?;
        closed
    }

    fn summary(&self) -> Option<String> {
        Some(format!(
            "sent {} frames on {}/{{{}}} ({:.1} MB{})",
            self.frames,
            self.key,
            self.ports.join(","),
            self.bytes as f64 / 1e6,
            if self.empty > 0 {
                format!(", {} empty messages for inputs that received nothing", self.empty)
            } else {
                String::new()
            }
        ))
    }
}
