//! sharpy's dataflow runtime: typed ports, node parameters, the `Node` trait and a scheduler that
//! runs a graph of nodes on a fixed pool of worker threads over bounded channels.
//!
//! The runtime knows nothing of hands. A graph file is turned into a [`PipelineSpec`] by the graph
//! crate; [`run`] executes it frame by frame, in order, deterministically.

#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod message;
pub mod node;
pub mod params;
pub mod scheduler;
pub mod stats;

pub use error::{BuildError, Cause, NodeError, PipelineError, RunError};
pub use message::{Message, Packet, PortType};
pub use node::{
    BuildContext, Flow, FrameContext, InputSpec, Inputs, Node, NodeFactory, NodeKind, OutputSpec, Outputs,
    Port, PortName,
};
pub use params::{ParamError, ParamKind, ParamSpec, ParamValue, Params};
pub use scheduler::{EdgeSpec, NodeInstance, PipelineSpec, RunOptions, RunReport, run};
pub use stats::{NodeStats, RunStats};
