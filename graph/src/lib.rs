//! sharpy's graph files: the RON schema users write, the registry of node kinds, the checks run
//! before anything starts, and the DOT view.
//!
//! `load` → [`GraphFile`] (syntax), `check` → [`CheckedGraph`] (semantics: kinds, ports, types,
//! cycles, parameters), `instantiate` → the runtime's `PipelineSpec`.

#![warn(missing_docs)]

pub mod check;
pub mod dot;
pub mod error;
pub mod registry;
pub mod schema;

pub use check::{CheckedEdge, CheckedGraph, CheckedNode, check};
pub use dot::to_dot;
pub use error::GraphError;
pub use registry::{DuplicateKind, Registry};
pub use schema::{EdgeDecl, GraphFile, NodeDecl, Override, OverrideError, ValueError, load, parse_graph};
