//! Errors of loading and checking a graph file: each names the file and, where it can, the
//! line, the node, the port or the parameter at fault.

use sharpy_runtime::Cause;
use std::fmt;
use std::path::PathBuf;

/// A graph file that cannot be run, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphError {
    /// The graph file (or `<string>` for in-memory graphs).
    pub file: PathBuf,
    /// 1-based line and column, where known.
    pub position: Option<(usize, usize)>,
    /// What is wrong and, where possible, how to fix it.
    pub message: String,
    /// The error behind it, where a node's build failed on a library call (a model or a
    /// recording that does not load): kept so that callers reach it with its own type.
    pub cause: Option<Cause>,
}

impl GraphError {
    /// An error in `file` at an optional position.
    pub fn new(
        file: impl Into<PathBuf>,
        position: Option<(usize, usize)>,
        message: impl Into<String>,
    ) -> Self {
        GraphError {
            file: file.into(),
            position,
            message: message.into(),
            cause: None,
        }
    }

    /// The same error with `cause` kept as its source.
    pub fn with_cause(mut self, cause: impl std::error::Error + Send + Sync + 'static) -> Self {
        self.cause = Some(Cause::new(cause));
        self
    }
}

impl fmt::Display for GraphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.position {
            Some((line, col)) => write!(f, "{}:{line}:{col}: {}", self.file.display(), self.message),
            None => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

impl std::error::Error for GraphError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.cause
            .as_ref()
            .map(|c| c as &(dyn std::error::Error + 'static))
    }
}
