//! The graph file format (RON). Field names are part of the user interface: `threads`,
//! `max_in_flight`, `nodes: [(id, kind, params)]`, `edges: [(from, to, delay, capacity)]`.

use crate::error::GraphError;
use ron::Value;
use ron::value::Number;
use serde::Deserialize;
use sharpy_runtime::ParamValue;
use std::collections::BTreeMap;
use std::path::Path;

/// Default worker threads.
pub const DEFAULT_THREADS: usize = 2;
/// Default frames a source may run ahead of the slowest sink.
pub const DEFAULT_MAX_IN_FLIGHT: usize = 4;

fn default_threads() -> usize {
    DEFAULT_THREADS
}
fn default_max_in_flight() -> usize {
    DEFAULT_MAX_IN_FLIGHT
}

/// A graph file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "graph")]
pub struct GraphFile {
    /// Worker threads (default 2).
    #[serde(default = "default_threads")]
    pub threads: usize,
    /// Frames a source may run ahead of the slowest sink (default 4).
    #[serde(default = "default_max_in_flight")]
    pub max_in_flight: usize,
    /// The nodes.
    pub nodes: Vec<NodeDecl>,
    /// The edges.
    #[serde(default)]
    pub edges: Vec<EdgeDecl>,
    /// Source text, for locating errors (not part of the format).
    #[serde(skip)]
    pub text: String,
}

/// One node: an id unique in the graph, a kind from the registry, optional parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "node")]
pub struct NodeDecl {
    /// Unique id, used in edges as `id.port`.
    pub id: String,
    /// Node kind (see `sharpy nodes`).
    pub kind: String,
    /// Parameters by name.
    #[serde(default)]
    pub params: BTreeMap<String, Value>,
}

/// One edge from an output port to an input port.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "edge")]
pub struct EdgeDecl {
    /// `node.output`.
    pub from: String,
    /// `node.input`.
    pub to: String,
    /// Frames of delay (feedback edges: 1).
    #[serde(default)]
    pub delay: u32,
    /// Packets the edge holds before its producer waits (default: `max_in_flight`).
    #[serde(default)]
    pub capacity: Option<usize>,
}

/// A `--set NODE.PARAM=VALUE` override.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Node id.
    pub node: String,
    /// Parameter name.
    pub param: String,
    /// The value as typed (RON; a bare word counts as a string).
    pub value: String,
}

/// Why a `--set` argument is not `NODE.PARAM=VALUE`; each variant keeps the argument as typed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OverrideError {
    /// No `=` in the argument.
    #[error("--set {arg:?}: expected NODE.PARAM=VALUE")]
    NoEquals {
        /// The argument as typed.
        arg: String,
    },
    /// No `.` between the node and the parameter.
    #[error("--set {arg:?}: expected NODE.PARAM=VALUE (no '.' in {target:?})")]
    NoDot {
        /// The argument as typed.
        arg: String,
        /// The part before the `=`.
        target: String,
    },
    /// The node or the parameter name is empty.
    #[error("--set {arg:?}: node and parameter names must not be empty")]
    EmptyName {
        /// The argument as typed.
        arg: String,
    },
}

impl std::str::FromStr for Override {
    type Err = OverrideError;
    fn from_str(s: &str) -> Result<Self, OverrideError> {
        let (target, value) = s
            .split_once('=')
            .ok_or_else(|| OverrideError::NoEquals { arg: s.to_string() })?;
        let (node, param) = target.split_once('.').ok_or_else(|| OverrideError::NoDot {
            arg: s.to_string(),
            target: target.to_string(),
        })?;
        if node.is_empty() || param.is_empty() {
            return Err(OverrideError::EmptyName { arg: s.to_string() });
        }
        Ok(Override {
            node: node.to_string(),
            param: param.to_string(),
            value: value.to_string(),
        })
    }
}

/// How deeply brackets may nest in a graph file (a graph needs 4 or 5 levels).
pub const RECURSION_LIMIT: usize = 64;

/// Parses graph text; `file` is used in error messages.
pub fn parse_graph(text: &str, file: &Path) -> Result<GraphFile, GraphError> {
    let options = ron::Options::default().with_recursion_limit(RECURSION_LIMIT);
    match options.from_str::<GraphFile>(text) {
        Ok(mut g) => {
            g.text = text.to_string();
            Ok(g)
        }
        Err(e) => {
            let what = match e.code {
                // ron's own text advises its API; a user needs the limit.
                ron::Error::ExceededRecursionLimit => {
                    format!("nested deeper than the {RECURSION_LIMIT} levels accepted")
                }
                code => code.to_string(),
            };
            Err(GraphError::new(
                file,
                Some((e.span.start.line, e.span.start.col)),
                format!("syntax error: {what}"),
            ))
        }
    }
}

/// The largest graph file read, bytes: a pipeline's graph is a few kilobytes, and the parser
/// holds several times the text in memory.
pub const MAX_GRAPH_BYTES: u64 = 1 << 20;

/// Reads and parses a graph file (at most [`MAX_GRAPH_BYTES`]).
pub fn load(path: &Path) -> Result<GraphFile, GraphError> {
    let cannot = |e: std::io::Error| GraphError::new(path, None, format!("cannot read the graph file: {e}"));
    let file = std::fs::File::open(path).map_err(cannot)?;
    let mut text = String::new();
    // Read one byte past the limit: a longer file is refused without reading it all.
    std::io::Read::read_to_string(&mut std::io::Read::take(file, MAX_GRAPH_BYTES + 1), &mut text)
        .map_err(cannot)?;
    if text.len() as u64 > MAX_GRAPH_BYTES {
        return Err(GraphError::new(
            path,
            None,
            format!(
                "the graph file is larger than the {} KiB accepted",
                MAX_GRAPH_BYTES >> 10
            ),
        ));
    }
    parse_graph(&text, path)
}

/// A RON value that is not a parameter value: what was found instead.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ValueError {
    /// A list with something other than numbers in it.
    #[error("a list may hold only numbers")]
    ListOfNonNumbers,
    /// `None` or `()`.
    #[error("no value given")]
    NoValue,
    /// A map or a struct.
    #[error("a map is not a parameter value")]
    Map,
    /// A byte string.
    #[error("bytes are not a parameter value")]
    Bytes,
}

/// Converts a RON value to a parameter value; the error says what was found.
pub fn param_value(v: &Value) -> Result<ParamValue, ValueError> {
    match v {
        Value::Bool(b) => Ok(ParamValue::Bool(*b)),
        Value::Number(n) => Ok(number(n)),
        Value::String(s) => Ok(ParamValue::Str(s.clone())),
        Value::Char(c) => Ok(ParamValue::Str(c.to_string())),
        Value::Seq(items) => items
            .iter()
            .map(|x| match x {
                Value::Number(n) => Ok(match number(n) {
                    ParamValue::Int(i) => i as f64,
                    ParamValue::Float(f) => f,
                    _ => f64::NAN,
                }),
                _ => Err(ValueError::ListOfNonNumbers),
            })
            .collect::<Result<Vec<f64>, ValueError>>()
            .map(ParamValue::FloatList),
        Value::Option(Some(inner)) => param_value(inner),
        Value::Option(None) | Value::Unit => Err(ValueError::NoValue),
        Value::Map(_) => Err(ValueError::Map),
        Value::Bytes(_) => Err(ValueError::Bytes),
    }
}

fn number(n: &Number) -> ParamValue {
    match n {
        Number::F32(_) | Number::F64(_) => ParamValue::Float(n.into_f64()),
        Number::U64(u) => i64::try_from(*u).map_or(ParamValue::Float(*u as f64), ParamValue::Int),
        _ => ParamValue::Int(n.into_f64() as i64),
    }
}

/// The 1-based line of the first occurrence of `needle` in `text`.
pub fn line_of(text: &str, needle: &str) -> Option<(usize, usize)> {
    let at = text.find(needle)?;
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = at - before.rfind('\n').map_or(0, |p| p + 1) + 1;
    Some((line, col))
}
