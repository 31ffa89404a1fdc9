//! Errors of the runtime: building a node from its parameters, a node failing on a frame, and a
//! run that stopped. Each names the node (and the frame where there is one).

use thiserror::Error;

/// A node could not be built from its parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BuildError {
    /// A parameter value is unusable (out of range, wrong type, a missing file...).
    #[error("parameter \"{param}\": {message}")]
    Param {
        /// The parameter's name.
        param: String,
        /// What is wrong and, where possible, what to do.
        message: String,
    },
    /// Anything else that prevents the node from being built.
    #[error("{0}")]
    Other(String),
}

impl BuildError {
    /// A parameter error.
    pub fn param(param: impl Into<String>, message: impl Into<String>) -> Self {
        BuildError::Param {
            param: param.into(),
            message: message.into(),
        }
    }
}

/// A node failed while starting, processing a frame or finishing.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{message}")]
pub struct NodeError {
    /// What went wrong, in words a user can act on.
    pub message: String,
}

impl NodeError {
    /// An error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        NodeError {
            message: message.into(),
        }
    }
}

impl From<String> for NodeError {
    fn from(message: String) -> Self {
        NodeError { message }
    }
}

impl From<&str> for NodeError {
    fn from(message: &str) -> Self {
        NodeError::new(message)
    }
}

impl From<std::io::Error> for NodeError {
    fn from(e: std::io::Error) -> Self {
        NodeError::new(e.to_string())
    }
}

/// Why a run stopped early.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RunError {
    /// A node returned an error.
    #[error("node \"{node}\" failed on frame {frame}: {message}")]
    NodeFailed {
        /// The node's id.
        node: String,
        /// The frame being processed.
        frame: u64,
        /// The node's message.
        message: String,
    },
    /// A node panicked; the panic was caught and the graph stopped.
    #[error("node \"{node}\" panicked on frame {frame}: {message}")]
    NodePanicked {
        /// The node's id.
        node: String,
        /// The frame being processed.
        frame: u64,
        /// The panic payload, where it was a string.
        message: String,
    },
    /// A node failed in `start` or `finish`.
    #[error("node \"{node}\" failed to {stage}: {message}")]
    Lifecycle {
        /// The node's id.
        node: String,
        /// `start` or `finish`.
        stage: &'static str,
        /// The node's message.
        message: String,
    },
    /// A node read an input or wrote an output in a way its declaration does not allow.
    #[error("node \"{node}\" on frame {frame}: {message}")]
    Port {
        /// The node's id.
        node: String,
        /// The frame being processed.
        frame: u64,
        /// What was wrong.
        message: String,
    },
    /// The run was interrupted (Ctrl-C or a stop request) after `frames` complete frames.
    #[error("interrupted after {frames} complete frames")]
    Interrupted {
        /// Frames that reached every sink.
        frames: u64,
    },
    /// The pipeline cannot run: a mistake in its construction that validation should have caught.
    #[error("invalid pipeline: {0}")]
    Invalid(String),
    /// No node could make progress; names the nodes that were waiting (a runtime bug, reported
    /// instead of hanging).
    #[error("pipeline stalled: {0}")]
    Stalled(String),
}
