//! The `zenoh_subscribe` source: delivers, frame by frame and in order, what a `zenoh_publish` in
//! another process sends (see the module docs of `bridge`); a frame that did not arrive is an
//! explicit empty message, counted.

use super::{Carried, END, Endpoints, LinkConfig, LinkParams, PortVisitor, SessionConfig};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_messages::wire;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params,
};
use std::collections::BTreeMap;
use std::time::Duration;
use zenoh::Wait;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// Registers the `zenoh_subscribe` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `zenoh_subscribe` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    super::with_outputs(NodeKind::new(
        "zenoh_subscribe",
        "receives over zenoh what a zenoh_publish sends (KEY/PORT), in frame order; a lost frame is an explicit empty message",
        |ctx, params| Ok(Box::new(SubscribeSource::build(ctx, params)?)),
    ))
    .params(LinkConfig::specs())
    .params(SessionConfig::specs())
    .params(SubscribeConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `zenoh_subscribe` node's own parameters (beside [`super::LinkConfig`]).
    pub struct SubscribeConfig {
        /// how long to wait for the first frame
        start_timeout_s: f64 = 60.0 => float(0.1, 3600.0, "s"),
        /// a publisher silent this long without having sent its end has gone: the stream ends here
        timeout_s: f64 = 5.0 => float(0.1, 3600.0, "s"),
    }
}

/// The frame a lost one is replaced by: its index, no pixels, no ground truth.
pub fn empty_frame(index: u64) -> sharpy_messages::Frame {
    <sharpy_messages::Frame as Carried>::empty(index)
}

/// The open session and its subscription to `KEY/**`.
struct Link {
    _session: zenoh::Session,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
}

/// Delivers the publisher's frames in order.
pub struct SubscribeSource {
    endpoints: Endpoints,
    key: String,
    ports: Vec<&'static str>,
    start_timeout: Duration,
    timeout: Duration,
    link: Option<Link>,
    /// Received and not yet delivered: per port (in `ports` order), by the sender's frame index.
    pending: Vec<BTreeMap<u64, Vec<u8>>>,
    /// The sender's index of the next frame to deliver (from the first message received).
    next: Option<u64>,
    /// Frames the sender says it sent, once its end message is in.
    end: Option<u64>,
    frames: u64,
    /// (port, sender frame) of every message that did not arrive.
    gaps: Vec<(&'static str, u64)>,
    /// Why the stream ended early, when the publisher went silent.
    silent: Option<String>,
}

impl SubscribeSource {
    /// Checks the parameters; the session opens in `start`.
    pub fn build(_: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let c = SubscribeConfig::from_params(params)?;
        let LinkParams {
            key,
            ports,
            endpoints,
        } = LinkParams::from_params(params)?;
        Ok(Self {
            endpoints,
            key,
            pending: vec![BTreeMap::new(); ports.len()],
            ports,
            start_timeout: Duration::from_secs_f64(c.start_timeout_s),
            timeout: Duration::from_secs_f64(c.timeout_s),
            link: None,
            next: None,
            end: None,
            frames: 0,
            gaps: Vec::new(),
            silent: None,
        })
    }

    /// Files one received sample; `Err` for a message that is not ours to read.
    fn file(&mut self, sample: &Sample) -> Result<(), NodeError> {
        let key = sample.key_expr().as_str();
        let Some(suffix) = key.strip_prefix(&self.key).and_then(|s| s.strip_prefix('/')) else {
            return Ok(());
        };
        let bytes = sample.payload().to_bytes();
        if suffix == END {
            let count: [u8; 8] = bytes.as_ref().try_into().map_err(|_| {
                NodeError::new(format!("{key}: an end message of {} bytes, not 8", bytes.len()))
            })?;
            self.end = Some(u64::from_le_bytes(count));
            return Ok(());
        }
        let Some(slot) = self.ports.iter().position(|p| *p == suffix) else {
            return Ok(()); // a port this side does not receive
        };
        let env = wire::envelope(&bytes).map_err(|e| NodeError::with_context(key, e))?;
        if self.next.is_none_or(|n| env.frame >= n) {
            self.pending[slot].insert(env.frame, bytes.into_owned());
        }
        Ok(())
    }

    /// Receives until every port has frame `r` or has moved past it (a gap), or the stream ends
    /// (`r` = `None`: until anything arrives). Returns false when the stream has ended first.
    fn gather(&mut self, r: Option<u64>) -> Result<bool, NodeError> {
        loop {
            let complete = match r {
                Some(r) => self
                    .pending
                    .iter()
                    .all(|p| p.contains_key(&r) || p.keys().next_back().is_some_and(|&f| f > r)),
                None => self.pending.iter().any(|p| !p.is_empty()),
            };
            if complete {
                return Ok(true);
            }
            if let Some(n) = self.end {
                // Everything sent before the end message is in: what is missing was lost.
                return Ok(r.is_some_and(|r| r < n));
            }
            let Some(link) = &self.link else {
                return Err("the zenoh session was not opened".into());
            };
            let wait = if self.next.is_none() {
                self.start_timeout
            } else {
                self.timeout
            };
            match link.subscriber.recv_timeout(wait) {
                Ok(Some(sample)) => self.file(&sample)?,
                Ok(None) => {
                    self.silent = Some(match self.next {
                        None => format!(
                            "nothing arrived on {}/** within {:.1} s",
                            self.key,
                            wait.as_secs_f64()
                        ),
                        Some(n) => format!(
                            "the publisher went silent after frame {} (nothing for {:.1} s, no end message)",
                            n.saturating_sub(1),
                            wait.as_secs_f64()
                        ),
                    });
                    return Ok(false);
                }
                Err(e) => return Err(NodeError::new(format!("receiving on {}/**: {e}", self.key))),
            }
        }
    }

    /// Decodes port `slot`'s message for frame `r` (or its empty stand-in) into `outputs`.
    fn deliver(&mut self, slot: usize, r: u64, outputs: &mut Outputs) -> Result<(), NodeError> {
        let port = self.ports[slot];
        let bytes = self.pending[slot].remove(&r);
        // Older frames can no longer be delivered.
        self.pending[slot] = self.pending[slot].split_off(&r);
        if bytes.is_none() {
            self.gaps.push((port, r));
        }
        let decode = Decode {
            outputs,
            key: format!("{}/{port}", self.key),
            bytes,
            frame: r,
        };
        super::visit_port(port, decode).unwrap_or_else(|| Err(NodeError::new(format!("no port {port:?}"))))
    }
}

/// Decodes one port's message of a frame into the outputs (the empty message when none came).
struct Decode<'a> {
    outputs: &'a mut Outputs,
    key: String,
    bytes: Option<Vec<u8>>,
    frame: u64,
}

impl PortVisitor for Decode<'_> {
    type Out = Result<(), NodeError>;
    fn visit<T: Carried>(self, port: &'static str) -> Self::Out {
        let msg = match self.bytes {
            Some(b) => {
                wire::decode::<T>(&b)
                    .map_err(|e| NodeError::new(format!("{}: {e}", self.key)))?
                    .1
            }
            None => T::empty(self.frame),
        };
        self.outputs.put(port, msg)
    }
}

impl Node for SubscribeSource {
    fn start(&mut self) -> Result<(), NodeError> {
        let session = self.endpoints.open().map_err(NodeError::from_error)?;
        let subscriber = session
            .declare_subscriber(format!("{}/**", self.key))
            // Back-pressure, not loss: a full queue holds the sender back.
            .with(FifoChannel::new(64))
            .wait()
            .map_err(|e| NodeError::new(format!("cannot subscribe to {}/**: {e}", self.key)))?;
        self.link = Some(Link {
            _session: session,
            subscriber,
        });
        Ok(())
    }

    fn process(&mut self, _: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        let r = match self.next {
            Some(r) => r,
            None => {
                // The first frame is whichever the publisher sent first.
                if !self.gather(None)? {
                    return Ok(Flow::EndOfStream);
                }
                self.pending
                    .iter()
                    .filter_map(|p| p.keys().next().copied())
                    .min()
                    .unwrap_or(0)
            }
        };
        self.next = Some(r);
        if !self.gather(Some(r))? {
            return Ok(Flow::EndOfStream);
        }
        for slot in 0..self.ports.len() {
            self.deliver(slot, r, outputs)?;
        }
        self.next = Some(r + 1);
        self.frames += 1;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some(link) = self.link.take() {
            drop(link.subscriber);
            super::close_session(link._session)?;
        }
        Ok(())
    }

    fn warnings(&self) -> u64 {
        self.gaps.len() as u64 + self.silent.is_some() as u64
    }

    fn summary(&self) -> Option<String> {
        let mut s = format!(
            "received {} frames on {}/{{{}}}",
            self.frames,
            self.key,
            self.ports.join(",")
        );
        if !self.gaps.is_empty() {
            let list: Vec<String> = self
                .gaps
                .iter()
                .take(8)
                .map(|(p, f)| format!("{p} {f}"))
                .collect();
            s += &format!(
                "; {} messages lost, delivered empty ({}{})",
                self.gaps.len(),
                list.join(", "),
                if self.gaps.len() > 8 { ", …" } else { "" }
            );
        }
        if let Some(why) = &self.silent {
            s += &format!("; stream ended early: {why}");
        }
        Some(s)
    }
}
