//! Errors of the runtime: building a node from its parameters, a node failing on a frame, and a
//! run that stopped. Each names the node (and the frame where there is one).

use std::fmt;
use std::sync::Arc;
use thiserror::Error;

/// A node could not be built from its parameters.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BuildError {
    /// A parameter value is unusable (out of range, wrong type, a missing file...).
    #[error("parameter \"{param}\": {message}")]
    Param {
        /// The parameter's name.
        param: String,
        /// What is wrong and, where possible, what to do (the cause's words included).
        message: String,
        /// The library error behind it (a model file that does not load, a recording that does
        /// not open), kept so that callers can walk to it with its own type.
        #[source]
        cause: Option<Cause>,
    },
    /// A library refused the node's configuration as a whole, no single parameter being at fault
    /// (an image size and a camera that together do not render): its words, and the error kept
    /// as the source.
    #[error("{message}")]
    Setup {
        /// What went wrong (the cause's words included).
        message: String,
        /// The library error.
        #[source]
        cause: Cause,
    },
}

impl BuildError {
    /// A parameter error with no underlying library error.
    pub fn param(param: impl Into<String>, message: impl Into<String>) -> Self {
        BuildError::Param {
            param: param.into(),
            message: message.into(),
            cause: None,
        }
    }

    /// A parameter whose value a library call refused: the error's words, and the error kept as
    /// the cause.
    pub fn param_error(
        param: impl Into<String>,
        error: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        BuildError::Param {
            param: param.into(),
            message: error.to_string(),
            cause: Some(Cause::new(error)),
        }
    }

    /// As [`Self::param_error`], the message being `context: error` (for example the value that
    /// was given, when the error does not name it).
    pub fn param_context(
        param: impl Into<String>,
        context: impl fmt::Display,
        error: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        BuildError::Param {
            param: param.into(),
            message: format!("{context}: {error}"),
            cause: Some(Cause::new(error)),
        }
    }

    /// A library call that refused the configuration as a whole ([`BuildError::Setup`]).
    pub fn setup(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        BuildError::Setup {
            message: error.to_string(),
            cause: Cause::new(error),
        }
    }
}

/// A pipeline that the scheduler refuses to run: a mistake in its construction that the graph
/// loader catches for graph files, re-checked so that a hand-built pipeline cannot make the
/// scheduler index out of bounds.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum PipelineError {
    /// No node at all.
    #[error("the pipeline has no nodes")]
    NoNodes,
    /// An edge names a node or a port index that does not exist.
    #[error("edge {from:?} -> {to:?} names a port that does not exist")]
    NoSuchPort {
        /// (node index, output port index).
        from: (usize, usize),
        /// (node index, input port index).
        to: (usize, usize),
    },
    /// An edge joins ports of different message types.
    #[error("\"{input}\" expects {expects} but \"{output}\" carries {carries}")]
    TypeMismatch {
        /// The consuming port, `node.input`.
        input: String,
        /// The input's message type.
        expects: String,
        /// The producing port, `node.output`.
        output: String,
        /// The output's message type.
        carries: String,
    },
    /// Two edges feed one input.
    #[error("input \"{node}.{input}\" has two edges")]
    TwoEdges {
        /// The node's id.
        node: String,
        /// The input port.
        input: &'static str,
    },
    /// A node was handed to two workers at once (a scheduler bug, reported instead of racing).
    #[error("node \"{node}\" was scheduled twice")]
    ScheduledTwice {
        /// The node's id.
        node: String,
    },
}

/// The error a node's failure came from, kept for callers that want its type
/// ([`NodeError::downcast_ref`]) or its own causes ([`std::error::Error::source`]). Two causes are
/// equal when they read the same.
#[derive(Clone)]
pub struct Cause(Arc<dyn std::error::Error + Send + Sync + 'static>);

impl Cause {
    /// Wraps `error`.
    pub fn new(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        Cause(Arc::new(error))
    }

    /// The error itself.
    pub fn get(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        &*self.0
    }
}

impl fmt::Debug for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&*self.0, f)
    }
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&*self.0, f)
    }
}

impl std::error::Error for Cause {
    /// The wrapped error itself (its text is this one's), so that a walk down the sources meets it
    /// with its own type.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&*self.0)
    }
}

impl PartialEq for Cause {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

/// A node failed while starting, processing a frame or finishing. The message reads whole, its
/// cause's words included (as the CLI prints it); the cause itself is kept as its `source`.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{message}")]
pub struct NodeError {
    /// What went wrong, in words a user can act on.
    pub message: String,
    /// The library error it came from, if any.
    #[source]
    pub cause: Option<Cause>,
}

impl NodeError {
    /// An error with this message and no underlying error.
    pub fn new(message: impl Into<String>) -> Self {
        NodeError {
            message: message.into(),
            cause: None,
        }
    }

    /// The failure of a library call: its words, and the error kept as the cause.
    pub fn from_error(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        NodeError {
            message: error.to_string(),
            cause: Some(Cause::new(error)),
        }
    }

    /// `context: error`, with the error kept as the cause.
    pub fn with_context(
        context: impl fmt::Display,
        error: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        NodeError {
            message: format!("{context}: {error}"),
            cause: Some(Cause::new(error)),
        }
    }

    /// The underlying error as type `E`, when it is one.
    pub fn downcast_ref<E: std::error::Error + 'static>(&self) -> Option<&E> {
        self.cause.as_ref()?.get().downcast_ref::<E>()
    }
}

impl From<String> for NodeError {
    fn from(message: String) -> Self {
        NodeError::new(message)
    }
}

impl From<&str> for NodeError {
    fn from(message: &str) -> Self {
        NodeError::new(message)
    }
}

impl From<std::io::Error> for NodeError {
    fn from(e: std::io::Error) -> Self {
        NodeError::from_error(e)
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
        /// The library error it came from, if any.
        #[source]
        cause: Option<Cause>,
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
        /// The library error it came from, if any.
        #[source]
        cause: Option<Cause>,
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
    Invalid(#[source] PipelineError),
    /// No node could make progress; names the nodes that were waiting (a runtime bug, reported
    /// instead of hanging).
    #[error("pipeline stalled: {0}")]
    Stalled(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_error_reads_whole_and_keeps_its_cause() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = NodeError::with_context("cannot open run.mcap", io);
        assert_eq!(e.to_string(), "cannot open run.mcap: no such file");
        assert_eq!(
            e.downcast_ref::<std::io::Error>().map(|io| io.kind()),
            Some(std::io::ErrorKind::NotFound)
        );
        let source = std::error::Error::source(&e).map(|s| s.to_string());
        assert_eq!(source.as_deref(), Some("no such file"));
        // A walk down the sources meets the io::Error with its own type.
        let chain = std::iter::successors(std::error::Error::source(&e), |s| s.source());
        assert!(
            chain
                .into_iter()
                .any(|s| s.downcast_ref::<std::io::Error>().is_some())
        );
        assert!(NodeError::new("plain").cause.is_none());
        assert_eq!(
            NodeError::from_error(std::fmt::Error).to_string(),
            std::fmt::Error.to_string()
        );
    }

    #[test]
    fn a_build_error_keeps_the_library_error_it_came_from() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = BuildError::param_context("model", "hand.npz", io);
        assert_eq!(e.to_string(), "parameter \"model\": hand.npz: no such file");
        let source = std::error::Error::source(&e).expect("a cause");
        let chain = std::iter::successors(Some(source), |s| s.source());
        assert!(
            chain
                .into_iter()
                .any(|s| s.downcast_ref::<std::io::Error>().is_some())
        );
        assert!(std::error::Error::source(&BuildError::param("model", "plain")).is_none());
        let setup = BuildError::setup(std::fmt::Error);
        assert_eq!(setup.to_string(), std::fmt::Error.to_string());
        assert!(std::error::Error::source(&setup).is_some());
    }
}
