//! The node contract: a node kind declares its ports and parameters up front and builds nodes;
//! a node processes one frame at a time, in order, and has optional lifecycle hooks.

use crate::error::{BuildError, NodeError};
use crate::message::{Message, Packet, PortType};
use crate::params::{ParamSpec, Params};
use std::any::Any;
use std::marker::PhantomData;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What a node tells the runtime after `process`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// The frame was processed; outputs are delivered.
    Continue,
    /// Only meaningful for sources (nodes without inputs): there is no frame at this index, the
    /// stream has ended. Outputs set during this call are discarded.
    EndOfStream,
}

/// A stage of a pipeline.
///
/// The runtime calls `start` once, then `process` once per frame with strictly increasing frame
/// indices (0, 1, 2, …) — never concurrently for one node — and finally `finish` exactly once,
/// whether the run ended normally, failed elsewhere, or was interrupted.
pub trait Node: Send {
    /// Processes one frame: read `inputs`, write `outputs`. An output left unset is delivered as
    /// an explicit "nothing". Returning an error stops the whole graph; the error is reported
    /// with this node's id and the frame index.
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError>;

    /// Called once before the first frame. An error stops the graph before any frame runs.
    fn start(&mut self) -> Result<(), NodeError> {
        Ok(())
    }

    /// Called once at the end, also after an error elsewhere or an interrupt: sinks flush and
    /// close their files here. An error is reported but every other node still finishes.
    fn finish(&mut self) -> Result<(), NodeError> {
        Ok(())
    }

    /// For sources: how many frames the stream will have, if known (drives the progress bar).
    fn expected_frames(&self) -> Option<u64> {
        None
    }

    /// A one-line summary printed at the end of a run (for example a metrics sink's table), if
    /// the node has one.
    fn summary(&self) -> Option<String> {
        None
    }

    /// How many inputs the node got past with a warning instead of an error so far (frames a
    /// source skipped, detections dropped as non-finite, …): `stats.json` reports it per node,
    /// and the node's [`Self::summary`] should say what they were.
    fn warnings(&self) -> u64 {
        0
    }
}

/// Per-frame context handed to `process`.
#[derive(Clone, Copy, Debug)]
pub struct FrameContext<'a> {
    /// Frame index, from 0.
    pub frame: u64,
    /// The node's id in the graph.
    pub node_id: &'a str,
    idle: Option<&'a AtomicUsize>,
}

impl<'a> FrameContext<'a> {
    /// The context of frame `frame` of node `node_id`, outside a pool (no idle workers).
    pub fn new(frame: u64, node_id: &'a str) -> Self {
        Self {
            frame,
            node_id,
            idle: None,
        }
    }

    /// The same context, reading the pool's count of idle workers from `idle`.
    pub fn with_idle_workers(self, idle: &'a AtomicUsize) -> Self {
        Self {
            idle: Some(idle),
            ..self
        }
    }

    /// How many of the pool's workers are waiting for work at this moment (0 outside a pool).
    /// A hint for a node that can split its frame's work over threads: while a worker idles, its
    /// core is free, so a helper thread takes time from no other node; when none idles, a helper
    /// would only compete with them. What a node computes must never depend on it.
    pub fn idle_workers(&self) -> usize {
        self.idle.map_or(0, |n| n.load(Ordering::Relaxed))
    }
}

/// A port's name with the message type it carries, declared once as a constant that a node's
/// kind (its port declarations) and its `process` (reads and writes) share, so the two cannot
/// name or type the port differently:
///
/// ```
/// use sharpy_runtime::{InputSpec, Port};
/// const FRAME: Port<u64> = Port::new("frame");
/// let spec: InputSpec = FRAME.required("the frame counter");
/// assert_eq!(spec.name, "frame");
/// ```
pub struct Port<T> {
    name: &'static str,
    message: PhantomData<fn() -> T>,
}

impl<T> Port<T> {
    /// The port named `name`.
    pub const fn new(name: &'static str) -> Self {
        Port {
            name,
            message: PhantomData,
        }
    }

    /// Its name.
    pub const fn name(&self) -> &'static str {
        self.name
    }
}

impl<T> Clone for Port<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Port<T> {}

impl<T> std::fmt::Debug for Port<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Port({:?})", self.name)
    }
}

impl<T: Message> Port<T> {
    /// This port as a required input.
    pub fn required(self, doc: &'static str) -> InputSpec {
        InputSpec::required::<T>(self.name, doc)
    }

    /// This port as an optional input.
    pub fn optional(self, doc: &'static str) -> InputSpec {
        InputSpec::optional::<T>(self.name, doc)
    }

    /// This port as an output.
    pub fn output(self, doc: &'static str) -> OutputSpec {
        OutputSpec::of::<T>(self.name, doc)
    }
}

/// What names a port of message type `T` in [`Inputs`] and [`Outputs`]: a typed [`Port`], or its
/// bare name (the type then given at the call).
pub trait PortName<T> {
    /// The port's name.
    fn port_name(&self) -> &str;
}

impl<T> PortName<T> for Port<T> {
    fn port_name(&self) -> &str {
        self.name
    }
}

impl<T> PortName<T> for &str {
    fn port_name(&self) -> &str {
        self
    }
}

/// An input port declaration.
#[derive(Clone, Debug)]
pub struct InputSpec {
    /// Port name (unique among the node's inputs).
    pub name: &'static str,
    /// Message type it accepts.
    pub ty: PortType,
    /// Whether the graph must connect it.
    pub required: bool,
    /// One line on what the port receives.
    pub doc: &'static str,
}

impl InputSpec {
    /// A required input of message type `T`.
    pub fn required<T: Message>(name: &'static str, doc: &'static str) -> Self {
        InputSpec {
            name,
            ty: PortType::of::<T>(),
            required: true,
            doc,
        }
    }
    /// An optional input of message type `T`: when unconnected it always receives "nothing".
    pub fn optional<T: Message>(name: &'static str, doc: &'static str) -> Self {
        InputSpec {
            required: false,
            ..Self::required::<T>(name, doc)
        }
    }
}

/// An output port declaration.
#[derive(Clone, Debug)]
pub struct OutputSpec {
    /// Port name (unique among the node's outputs).
    pub name: &'static str,
    /// Message type it carries.
    pub ty: PortType,
    /// One line on what the port sends.
    pub doc: &'static str,
}

impl OutputSpec {
    /// An output of message type `T`.
    pub fn of<T: Message>(name: &'static str, doc: &'static str) -> Self {
        OutputSpec {
            name,
            ty: PortType::of::<T>(),
            doc,
        }
    }
}

/// What a node's constructor gets besides its parameters.
#[derive(Clone, Debug)]
pub struct BuildContext {
    /// The node's id in the graph.
    pub node_id: String,
    /// Folder where sinks write their files (created by the caller).
    pub out_dir: PathBuf,
    /// Folder of the graph file, against which relative paths in parameters are resolved.
    pub base_dir: PathBuf,
}

impl BuildContext {
    /// Resolves a path parameter: relative paths are taken from the working directory when they
    /// exist there, otherwise from the graph file's folder.
    pub fn resolve_path(&self, p: &str) -> PathBuf {
        let path = PathBuf::from(p);
        if path.is_absolute() || path.exists() {
            path
        } else {
            self.base_dir.join(path)
        }
    }

    /// A path inside the output folder.
    pub fn out_path(&self, file: &str) -> PathBuf {
        self.out_dir.join(file)
    }
}

/// Builds a node of one kind from checked parameters.
pub type NodeFactory = Arc<dyn Fn(&BuildContext, &Params) -> Result<Box<dyn Node>, BuildError> + Send + Sync>;

/// A node kind: its name, documentation, ports, parameters and constructor.
#[derive(Clone)]
pub struct NodeKind {
    /// Name used as `kind:` in graph files.
    pub name: &'static str,
    /// One line on what the node does.
    pub doc: &'static str,
    /// Input ports.
    pub inputs: Vec<InputSpec>,
    /// Output ports.
    pub outputs: Vec<OutputSpec>,
    /// Parameters.
    pub params: Vec<ParamSpec>,
    /// Constructor.
    pub factory: NodeFactory,
}

impl std::fmt::Debug for NodeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeKind")
            .field("name", &self.name)
            .field("inputs", &self.inputs)
            .field("outputs", &self.outputs)
            .field("params", &self.params)
            .finish()
    }
}

impl NodeKind {
    /// A kind with no ports or parameters yet; add them with the builder methods.
    pub fn new(
        name: &'static str,
        doc: &'static str,
        factory: impl Fn(&BuildContext, &Params) -> Result<Box<dyn Node>, BuildError> + Send + Sync + 'static,
    ) -> Self {
        NodeKind {
            name,
            doc,
            inputs: Vec::new(),
            outputs: Vec::new(),
            params: Vec::new(),
            factory: Arc::new(factory),
        }
    }
    /// Adds an input port.
    pub fn input(mut self, spec: InputSpec) -> Self {
        self.inputs.push(spec);
        self
    }
    /// Adds an output port.
    pub fn output(mut self, spec: OutputSpec) -> Self {
        self.outputs.push(spec);
        self
    }
    /// Adds a parameter.
    pub fn param(mut self, spec: ParamSpec) -> Self {
        self.params.push(spec);
        self
    }
    /// Declares parameters, in order (a [`node_config!`](crate::node_config) struct's `specs()`).
    pub fn params(mut self, specs: impl IntoIterator<Item = ParamSpec>) -> Self {
        self.params.extend(specs);
        self
    }
    /// Whether this kind is a source (has no inputs).
    pub fn is_source(&self) -> bool {
        self.inputs.is_empty()
    }
}

/// The inputs of one node for one frame, by port name.
pub struct Inputs {
    pub(crate) names: Vec<&'static str>,
    pub(crate) types: Vec<PortType>,
    pub(crate) packets: Vec<Packet>,
}

impl Inputs {
    /// Inputs from (declared ports, packets), for calling a node directly in tests.
    pub fn from_parts(specs: &[InputSpec], packets: Vec<Packet>) -> Self {
        Inputs {
            names: specs.iter().map(|s| s.name).collect(),
            types: specs.iter().map(|s| s.ty).collect(),
            packets,
        }
    }

    fn index(&self, name: &str) -> Result<usize, NodeError> {
        self.names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| NodeError::new(format!("node reads undeclared input \"{name}\"")))
    }

    /// The message on input `name`, or `None` for "nothing" (an unconnected optional input, the
    /// first frame of a delayed edge, or a producer that sent nothing this frame).
    pub fn get<T: Message>(&self, port: impl PortName<T>) -> Result<Option<&T>, NodeError> {
        let name = port.port_name();
        let i = self.index(name)?;
        // A packet list shorter than the declared inputs (built by hand) has nothing there.
        match self.packets.get(i).and_then(Option::as_ref) {
            None => Ok(None),
            Some(p) => (p.as_ref() as &dyn Any)
                .downcast_ref::<T>()
                .map(Some)
                .ok_or_else(|| {
                    NodeError::new(format!(
                        "input \"{name}\" carries {} but the node reads it as {}",
                        self.types[i],
                        crate::message::message_name::<T>()
                    ))
                }),
        }
    }

    /// The shared message on input `name`, to pass on without copying.
    pub fn get_arc<T: Message>(&self, port: impl PortName<T>) -> Result<Option<Arc<T>>, NodeError> {
        let name = port.port_name();
        let i = self.index(name)?;
        match &self.packets[i] {
            None => Ok(None),
            Some(p) => p.clone().downcast::<T>().map(Some).map_err(|_| {
                NodeError::new(format!(
                    "input \"{name}\" carries {} but the node reads it as {}",
                    self.types[i],
                    crate::message::message_name::<T>()
                ))
            }),
        }
    }

    /// The message on input `name`; "nothing" is an error naming the port.
    pub fn require<T: Message>(&self, port: impl PortName<T>) -> Result<&T, NodeError> {
        let name = port.port_name();
        self.get::<T>(name)?
            .ok_or_else(|| NodeError::new(format!("input \"{name}\" received nothing")))
    }
}

/// The outputs of one node for one frame, by port name.
pub struct Outputs {
    pub(crate) names: Vec<&'static str>,
    pub(crate) types: Vec<PortType>,
    pub(crate) packets: Vec<Packet>,
}

impl Outputs {
    /// Empty outputs for the declared ports, for calling a node directly in tests.
    pub fn for_specs(specs: &[OutputSpec]) -> Self {
        Outputs {
            names: specs.iter().map(|s| s.name).collect(),
            types: specs.iter().map(|s| s.ty).collect(),
            packets: vec![None; specs.len()],
        }
    }

    /// Sets output `name` for this frame.
    pub fn put<T: Message>(&mut self, port: impl PortName<T>, value: T) -> Result<(), NodeError> {
        self.put_arc(port, Arc::new(value))
    }

    /// Sets output `name` to a shared message (no copy).
    pub fn put_arc<T: Message>(&mut self, port: impl PortName<T>, value: Arc<T>) -> Result<(), NodeError> {
        let name = port.port_name();
        let i = self
            .names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| NodeError::new(format!("node writes undeclared output \"{name}\"")))?;
        if self.types[i] != PortType::of::<T>() {
            return Err(NodeError::new(format!(
                "output \"{name}\" is declared as {} but the node wrote {}",
                self.types[i],
                crate::message::message_name::<T>()
            )));
        }
        self.packets[i] = Some(value);
        Ok(())
    }

    /// The message set on output `name`, if any (for tests).
    pub fn get<T: Message>(&self, port: impl PortName<T>) -> Option<&T> {
        let name = port.port_name();
        let i = self.names.iter().position(|n| *n == name)?;
        self.packets[i].as_ref()?.downcast_ref::<T>()
    }
}
