//! The zenoh bridge nodes: `zenoh_publish` (a sink) sends the messages on its inputs to another
//! process, `zenoh_subscribe` (a source) delivers them there, so one graph runs across processes or
//! machines (a camera and the network on a small device, the tracker on a workstation).
//!
//! Every message travels in the wire encoding of [`sharpy_messages::wire`] (versioned, with its
//! frame index and timestamp) on the key `KEY/PORT` (`PORT` one of [`PORTS`]). For each frame the
//! publisher sends one message per connected input — an empty one of the port's type when the
//! input received nothing — and at the end a message on `KEY/end` holding the frame count. The
//! transport is reliable and in order (TCP, blocking congestion control, one priority), so a
//! frame the subscriber does not get is a gap, not a reordering: it delivers an explicit empty
//! message for it (a frame without pixels, an empty hand list), counts it in its warnings and
//! goes on with the next.
//!
//! Sessions connect only where told: `connect` and `listen` endpoints (`tcp/HOST:PORT`, comma
//! separated); multicast scouting and gossip are off.

pub mod publish;
pub mod ros2;
pub mod subscribe;

use sharpy_messages::wire::Wire;
use sharpy_messages::{Frame, HandStates, Hands, Image, Intrinsics, Labelled, Matches, Uncertainties};
use sharpy_runtime::{BuildError, InputSpec, Message, NodeKind, OutputSpec};
use zenoh::Wait;

/// A message type a bridge carries: what stands in for a frame whose message did not come.
pub(crate) trait Carried: Wire + Message + Clone {
    /// The empty message of frame `frame` (no pixels, no hands).
    fn empty(frame: u64) -> Self;
}

/// What a bridge node does with one port's message, for its message type `T`: encode or decode it.
pub(crate) trait PortVisitor {
    /// What a visit gives.
    type Out;
    /// Visits `port`, of type `T`.
    fn visit<T: Carried>(self, port: &'static str) -> Self::Out;
}

/// The one table of the ports a bridge carries, in pipeline order: name, message type, and what
/// the publisher's input and the subscriber's output hold. It makes [`PORTS`], the two nodes'
/// port specs and [`visit_port`].
macro_rules! bridge_ports {
    ($($port:literal => $ty:ident, $sent:literal, $received:literal;)*) => {
        /// The ports a bridge carries, in pipeline order, with the message type of each.
        pub const PORTS: [(&str, &str); [$($port),*].len()] = [$(($port, stringify!($ty))),*];

        /// The publisher's inputs: one optional input per port.
        pub(crate) fn with_inputs(kind: NodeKind) -> NodeKind {
            kind $(.input(InputSpec::optional::<$ty>($port, $sent)))*
        }

        /// The subscriber's outputs: one per port.
        pub(crate) fn with_outputs(kind: NodeKind) -> NodeKind {
            kind $(.output(OutputSpec::of::<$ty>($port, $received)))*
        }

        /// Runs `v` on `port` with its message type; `None` for a name that is not a port.
        pub(crate) fn visit_port<V: PortVisitor>(port: &str, v: V) -> Option<V::Out> {
            match port {
                $($port => Some(v.visit::<$ty>($port)),)*
                _ => None,
            }
        }
    };
}

bridge_ports! {
    "frame" => Frame, "frames to send", "received frames (an empty frame, no pixels, for one that was lost)";
    "hands" => Hands, "detections to send", "received detections";
    "labelled" => Labelled, "labelled hands to send", "received labelled hands";
    "matches" => Matches, "correspondences to send", "received correspondences";
    "states" => HandStates, "hand states to send", "received hand states";
    "uncertainty" => Uncertainties, "uncertainties to send", "received uncertainties";
}

impl Carried for Frame {
    fn empty(index: u64) -> Self {
        Frame {
            index,
            timestamp_ns: 0,
            intrinsics: Intrinsics::default(),
            color: Image::new(0, 0, [0; 3]),
            depth: Image::new(0, 0, 0),
            ground_truth: None,
        }
    }
}

/// The per-hand messages: empty is no hands.
macro_rules! carried_hand_lists {
    ($($ty:ident),*) => {
        $(impl Carried for $ty {
            fn empty(frame: u64) -> Self {
                $ty { frame, hands: vec![] }
            }
        })*
    };
}
carried_hand_lists!(Hands, Labelled, Matches, HandStates, Uncertainties);

/// The key suffix of the end-of-stream message.
pub const END: &str = "end";

sharpy_runtime::node_config! {
    /// The zenoh session every zenoh node opens: its mode and where it connects or listens.
    pub struct SessionConfig {
        /// zenoh session mode
        mode: String = "peer".to_string() => choice(&["peer", "client"]),
        /// endpoints to connect to, comma separated (tcp/HOST:PORT)
        connect: String = String::new() => text(),
        /// endpoints to accept connections on, comma separated (tcp/HOST:PORT)
        listen: String = String::new() => text(),
    }
}

sharpy_runtime::node_config! {
    /// What both bridge nodes carry (beside their [`SessionConfig`]).
    pub struct LinkConfig {
        /// key expression prefix: port P travels on KEY/P (publisher and subscriber give the same)
        key: String = "sharpy".to_string() => text(),
        /// the ports carried, comma separated (frame, hands, labelled, matches, states, uncertainty); publisher and subscriber list the same
        ports: String = "frame".to_string() => text(),
    }
}

/// A bridge node's [`LinkConfig`], checked: the key, the ports carried, the endpoints.
pub(crate) struct LinkParams {
    pub key: String,
    pub ports: Vec<&'static str>,
    pub endpoints: Endpoints,
}

impl LinkParams {
    /// Reads and checks the link parameters of a bridge node.
    pub(crate) fn from_params(params: &sharpy_runtime::Params) -> Result<Self, BuildError> {
        let c = LinkConfig::from_params(params)?;
        check_key(&c.key)?;
        Ok(LinkParams {
            ports: parse_ports(&c.ports)?,
            endpoints: Endpoints::from_params(params)?,
            key: c.key,
        })
    }
}

/// Where a session connects and listens, from a node's parameters.
pub(crate) struct Endpoints {
    pub mode: String,
    pub connect: Vec<String>,
    pub listen: Vec<String>,
}

impl Endpoints {
    /// Reads and checks a node's [`SessionConfig`].
    pub(crate) fn from_params(params: &sharpy_runtime::Params) -> Result<Self, BuildError> {
        let c = SessionConfig::from_params(params)?;
        Self::parse(&c.mode, &c.connect, &c.listen)
    }

    /// Parses the comma-separated `connect` and `listen` parameters; at least one endpoint must be
    /// given (scouting is off, so a session with none would reach nobody).
    pub(crate) fn parse(mode: &str, connect: &str, listen: &str) -> Result<Self, BuildError> {
        let list = |name: &str, s: &str| -> Result<Vec<String>, BuildError> {
            let items: Vec<String> = s
                .split(',')
                .map(|e| e.trim().to_string())
                .filter(|e| !e.is_empty())
                .collect();
            for e in &items {
                if !e.starts_with("tcp/") || !e[4..].contains(':') {
                    return Err(BuildError::param(
                        name,
                        format!("{e:?} is not a TCP endpoint; write tcp/HOST:PORT, e.g. tcp/127.0.0.1:7447"),
                    ));
                }
            }
            Ok(items)
        };
        let e = Endpoints {
            mode: mode.to_string(),
            connect: list("connect", connect)?,
            listen: list("listen", listen)?,
        };
        if e.connect.is_empty() && e.listen.is_empty() {
            return Err(BuildError::param(
                "connect",
                "no endpoint: give `connect` (tcp/HOST:PORT of the other side) or `listen` (tcp/HOST:PORT to accept it on)",
            ));
        }
        Ok(e)
    }

    /// Opens a session on these endpoints only.
    pub(crate) fn open(&self) -> Result<zenoh::Session, SessionError> {
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        let settings = [
            ("mode", format!("{:?}", self.mode)),
            ("connect/endpoints", json(&self.connect)),
            ("listen/endpoints", json(&self.listen)),
            ("scouting/multicast/enabled", "false".into()),
            ("scouting/gossip/enabled", "false".into()),
        ];
        for (key, value) in settings {
            c.insert_json5(key, &value)
                .map_err(|source| SessionError::Config { key, value, source })?;
        }
        zenoh::open(c).wait().map_err(|source| SessionError::Open {
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            source,
        })
    }
}

/// Why a zenoh session could not be opened.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SessionError {
    /// zenoh refused a configuration setting.
    #[error("zenoh configuration {key} = {value}: {source}")]
    Config {
        /// The setting's key.
        key: &'static str,
        /// Its value (JSON5).
        value: String,
        /// What zenoh said.
        #[source]
        source: zenoh::Error,
    },
    /// The session did not open (an endpoint that cannot be bound or reached).
    #[error("cannot open a zenoh session (connect {connect:?}, listen {listen:?}): {source}")]
    Open {
        /// The endpoints to connect to.
        connect: Vec<String>,
        /// The endpoints to listen on.
        listen: Vec<String>,
        /// What zenoh said.
        #[source]
        source: zenoh::Error,
    },
}

/// Closes a zenoh node's session at its `finish`, after its publishers or subscribers are dropped.
pub(crate) fn close_session(session: zenoh::Session) -> Result<(), sharpy_runtime::NodeError> {
    session
        .close()
        .wait()
        .map_err(|e| sharpy_runtime::NodeError::new(format!("closing the zenoh session: {e}")))
}

/// Parses a comma-separated port list against [`PORTS`].
pub(crate) fn parse_ports(s: &str) -> Result<Vec<&'static str>, BuildError> {
    let mut out = Vec::new();
    for p in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((name, _)) = PORTS.iter().find(|(n, _)| *n == p) else {
            let names: Vec<&str> = PORTS.iter().map(|(n, _)| *n).collect();
            return Err(BuildError::param(
                "ports",
                format!("unknown port {p:?}; expected some of {}", names.join(", ")),
            ));
        };
        if !out.contains(name) {
            out.push(*name);
        }
    }
    if out.is_empty() {
        return Err(BuildError::param("ports", "no port to carry"));
    }
    Ok(out)
}

/// Checks a key expression prefix: non-empty, no wildcards, no leading or trailing `/`.
pub(crate) fn check_key(key: &str) -> Result<(), BuildError> {
    if key.is_empty() || key.starts_with('/') || key.ends_with('/') || key.contains(['*', '$', '?', '#']) {
        return Err(BuildError::param(
            "key",
            format!(
                "{key:?} is not a plain key prefix; write e.g. sharpy/camera0 (no wildcards, no leading or trailing /)"
            ),
        ));
    }
    Ok(())
}
