//! The checks a graph passes before anything runs: threads, ids, kinds, parameters (with
//! `--set` overrides), edges, port types, required inputs, sources and delay-free cycles.

use crate::error::GraphError;
use crate::registry::{Registry, closest};
use crate::schema::{EdgeDecl, GraphFile, Override, ValueError, line_of, param_value};
use sharpy_runtime::{
    BuildContext, EdgeSpec, NodeInstance, NodeKind, ParamError, ParamKind, ParamValue, Params, PipelineSpec,
};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Most worker threads a graph may ask for.
pub const MAX_THREADS: usize = 256;
/// The most nodes a graph may have (a pipeline has tens; the limit keeps a generated or damaged
/// file from costing a build of millions of nodes).
pub const MAX_NODES: usize = 4096;
/// Longest delay an edge may have (frames).
pub const MAX_DELAY: u32 = 64;
/// Longest node id, kind or parameter name (characters). Every error message quotes such names,
/// so the limit also keeps a damaged file from turning one error into megabytes of text.
pub const MAX_NAME: usize = 128;

/// A node whose kind exists and whose parameters passed their checks.
#[derive(Clone, Debug)]
pub struct CheckedNode {
    /// Node id.
    pub id: String,
    /// Its kind.
    pub kind: NodeKind,
    /// Checked parameters, defaults filled in.
    pub params: Params,
}

/// An edge whose ends exist and whose types agree.
#[derive(Clone, Debug)]
pub struct CheckedEdge {
    /// (node index, output port index).
    pub from: (usize, usize),
    /// (node index, input port index).
    pub to: (usize, usize),
    /// Frames of delay.
    pub delay: u32,
    /// Queue bound.
    pub capacity: usize,
    /// The edge as written.
    pub decl: EdgeDecl,
}

/// A graph that passed every check and can be instantiated.
#[derive(Clone, Debug)]
pub struct CheckedGraph {
    /// The graph file.
    pub file: PathBuf,
    /// Worker threads.
    pub threads: usize,
    /// Frames a source may run ahead of the slowest sink.
    pub max_in_flight: usize,
    /// Nodes, in file order.
    pub nodes: Vec<CheckedNode>,
    /// Edges, in file order.
    pub edges: Vec<CheckedEdge>,
}

struct Ctx<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, near: Option<&str>, message: impl Into<String>) -> GraphError {
        let position = near.and_then(|n| line_of(self.text, n));
        GraphError::new(self.file, position, message)
    }
}

/// Checks a parsed graph against the registry, applying `overrides` first.
pub fn check(
    graph: &GraphFile,
    file: &Path,
    registry: &Registry,
    overrides: &[Override],
) -> Result<CheckedGraph, GraphError> {
    let cx = Ctx {
        file,
        text: &graph.text,
    };
    if graph.threads == 0 || graph.threads > MAX_THREADS {
        return Err(cx.err(
            Some("threads"),
            format!(
                "threads: {} is out of range: expected 1 to {MAX_THREADS}",
                graph.threads
            ),
        ));
    }
    if graph.max_in_flight == 0 {
        return Err(cx.err(Some("max_in_flight"), "max_in_flight: must be at least 1"));
    }
    if graph.nodes.is_empty() {
        return Err(cx.err(None, "the graph has no nodes"));
    }
    if graph.nodes.len() > MAX_NODES {
        return Err(cx.err(
            None,
            format!(
                "the graph has {} nodes, more than the {MAX_NODES} accepted",
                graph.nodes.len()
            ),
        ));
    }

    names_within_limit(&cx, graph, overrides)?;

    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, n) in graph.nodes.iter().enumerate() {
        let near = format!("\"{}\"", n.id);
        if n.id.is_empty() || n.id.contains('.') || n.id.chars().any(char::is_whitespace) {
            return Err(cx.err(
                Some(&near),
                format!(
                    "node id {:?} is not valid: use letters, digits, '_' or '-', no '.'",
                    n.id
                ),
            ));
        }
        if index.insert(&n.id, i).is_some() {
            return Err(cx.err(Some(&near), format!("duplicate node id \"{}\"", n.id)));
        }
    }

    let mut given: Vec<BTreeMap<String, ParamValue>> = Vec::with_capacity(graph.nodes.len());
    let mut kinds: Vec<&NodeKind> = Vec::with_capacity(graph.nodes.len());
    for n in &graph.nodes {
        let Some(kind) = registry.get(&n.kind) else {
            let near = format!("\"{}\"", n.kind);
            if let Some(reason) = registry.absent_reason(&n.kind) {
                return Err(cx.err(
                    Some(&near),
                    format!(
                        "node \"{}\": kind \"{}\" is not in this build: {reason}",
                        n.id, n.kind
                    ),
                ));
            }
            let hint = match registry.closest(&n.kind).as_slice() {
                [] => String::from(" (see `sharpy nodes` for the known kinds)"),
                c => format!("; did you mean {}?", quoted_list(c)),
            };
            return Err(cx.err(
                Some(&near),
                format!("node \"{}\": unknown kind \"{}\"{hint}", n.id, n.kind),
            ));
        };
        kinds.push(kind);
        let mut values = BTreeMap::new();
        for (name, v) in &n.params {
            let value = param_value(v).map_err(|m| {
                cx.err(
                    Some(&format!("\"{name}\"")),
                    format!("node \"{}\": parameter \"{name}\": {m}", n.id),
                )
            })?;
            values.insert(name.clone(), value);
        }
        given.push(values);
    }

    for o in overrides {
        let Some(&i) = index.get(o.node.as_str()) else {
            let hint = closest(&o.node, index.keys().copied());
            return Err(GraphError::new(
                file,
                None,
                format!(
                    "--set {}.{}: no node \"{}\" in the graph{}",
                    o.node,
                    o.param,
                    o.node,
                    did_you_mean(&hint)
                ),
            ));
        };
        let Some(spec) = kinds[i].params.iter().find(|p| p.name == o.param) else {
            // Before the value is read: a misspelt name must not surface as a bad value.
            return Err(GraphError::new(
                file,
                None,
                format!(
                    "--set {}.{}={}: node \"{}\" ({}) has no parameter \"{}\"{}",
                    o.node,
                    o.param,
                    o.value,
                    o.node,
                    kinds[i].name,
                    o.param,
                    unknown_param_hint(&o.param, &kinds[i].params)
                ),
            ));
        };
        // Checked against the kind's range or choices here, so that the error names the --set
        // and not the node's line in the file.
        let value = override_value(&o.value, Some(&spec.kind))
            .and_then(|v| spec.check(v).map_err(OverrideValueError::from))
            .map_err(|m| {
                GraphError::new(
                    file,
                    None,
                    format!("--set {}.{}={}: {m}", o.node, o.param, o.value),
                )
            })?;
        given[i].insert(o.param.clone(), value);
    }

    let mut nodes = Vec::with_capacity(graph.nodes.len());
    for ((n, kind), values) in graph.nodes.iter().zip(&kinds).zip(given) {
        let params = Params::resolve(&kind.params, values).map_err(|(param, message)| {
            let near = if n.params.contains_key(&param) {
                format!("\"{param}\"")
            } else {
                format!("\"{}\"", n.id)
            };
            let hint = if kind.params.iter().any(|p| p.name == param) {
                String::new()
            } else {
                did_you_mean(&closest(&param, kind.params.iter().map(|p| p.name)))
            };
            cx.err(
                Some(&near),
                format!("node \"{}\": parameter \"{param}\": {message}{hint}", n.id),
            )
        })?;
        nodes.push(CheckedNode {
            id: n.id.clone(),
            kind: (*kind).clone(),
            params,
        });
    }

    let mut edges = Vec::with_capacity(graph.edges.len());
    let mut fed: HashMap<(usize, usize), &str> = HashMap::new();
    for e in &graph.edges {
        let near = format!("\"{}\"", e.to);
        let (from_node, from_port) = endpoint(&cx, &e.from, &index, &nodes, Dir::Output)?;
        let (to_node, to_port) = endpoint(&cx, &e.to, &index, &nodes, Dir::Input)?;
        let out = &nodes[from_node].kind.outputs[from_port];
        let inp = &nodes[to_node].kind.inputs[to_port];
        if out.ty != inp.ty {
            return Err(cx.err(
                Some(&near),
                format!(
                    "\"{}\" expects {} but \"{}\" carries {}",
                    e.to, inp.ty, e.from, out.ty
                ),
            ));
        }
        if let Some(first) = fed.insert((to_node, to_port), &e.from) {
            return Err(cx.err(
                Some(&near),
                format!(
                    "input \"{}\" has two edges (from \"{first}\" and \"{}\"); an input takes one edge",
                    e.to, e.from
                ),
            ));
        }
        if e.delay > MAX_DELAY {
            return Err(cx.err(
                Some(&near),
                format!(
                    "edge \"{}\" -> \"{}\": delay {} is out of range: expected 0 to {MAX_DELAY}",
                    e.from, e.to, e.delay
                ),
            ));
        }
        let capacity = e.capacity.unwrap_or(graph.max_in_flight);
        if capacity == 0 {
            return Err(cx.err(
                Some(&near),
                format!("edge \"{}\" -> \"{}\": capacity must be at least 1", e.from, e.to),
            ));
        }
        edges.push(CheckedEdge {
            from: (from_node, from_port),
            to: (to_node, to_port),
            delay: e.delay,
            capacity,
            decl: e.clone(),
        });
    }

    for (i, n) in nodes.iter().enumerate() {
        for (p, input) in n.kind.inputs.iter().enumerate() {
            if input.required && !fed.contains_key(&(i, p)) {
                return Err(cx.err(
                    Some(&format!("\"{}\"", n.id)),
                    format!(
                        "input \"{}\" of \"{}\" ({}) is required but not connected: add an edge to \"{}.{}\" carrying {}",
                        input.name, n.id, n.kind.name, n.id, input.name, input.ty
                    ),
                ));
            }
        }
    }
    if !nodes.iter().any(|n| n.kind.is_source()) {
        return Err(cx.err(None, "the graph has no source node (a node kind without inputs)"));
    }
    if let Some(cycle) = find_cycle(nodes.len(), &edges) {
        let names: Vec<&str> = cycle.iter().map(|&i| nodes[i].id.as_str()).collect();
        return Err(cx.err(
            None,
            format!(
                "cycle without a delay: {} -> {}; mark one of its edges with `delay: 1`",
                names.join(" -> "),
                names[0]
            ),
        ));
    }

    Ok(CheckedGraph {
        file: file.to_path_buf(),
        threads: graph.threads,
        max_in_flight: graph.max_in_flight,
        nodes,
        edges,
    })
}

/// Refuses a node id, kind, parameter name or edge end longer than [`MAX_NAME`] before any
/// message quotes it, naming its start and its length.
fn names_within_limit(cx: &Ctx, graph: &GraphFile, overrides: &[Override]) -> Result<(), GraphError> {
    // An edge end is NODE.PORT: two names.
    const EDGE_END: usize = 2 * MAX_NAME + 1;
    let in_file = graph.nodes.iter().flat_map(|n| {
        [("node id", n.id.as_str()), ("node kind", n.kind.as_str())]
            .into_iter()
            .chain(n.params.keys().map(|k| ("parameter name", k.as_str())))
            .map(|(what, name)| (what, name, MAX_NAME))
    });
    let edges = graph.edges.iter().flat_map(|e| {
        [
            ("edge end", e.from.as_str(), EDGE_END),
            ("edge end", e.to.as_str(), EDGE_END),
        ]
    });
    let set = overrides.iter().flat_map(|o| {
        [
            ("--set node", o.node.as_str(), MAX_NAME),
            ("--set parameter", o.param.as_str(), MAX_NAME),
        ]
    });
    let too_long = |(what, name, limit): (&str, &str, usize)| {
        let length = name.chars().count();
        (length > limit).then(|| {
            let start: String = name.chars().take(32).collect();
            cx.err(
                Some(&format!("\"{start}")),
                format!("{what} \"{start}…\" is {length} characters long, over the limit of {limit}"),
            )
        })
    };
    in_file
        .chain(edges)
        .chain(set)
        .find_map(too_long)
        .map_or(Ok(()), Err)
}

#[derive(Clone, Copy, PartialEq)]
enum Dir {
    Input,
    Output,
}

fn endpoint(
    cx: &Ctx,
    s: &str,
    index: &HashMap<&str, usize>,
    nodes: &[CheckedNode],
    dir: Dir,
) -> Result<(usize, usize), GraphError> {
    let near = format!("\"{s}\"");
    let Some((node, port)) = s.split_once('.') else {
        return Err(cx.err(Some(&near), format!("edge end \"{s}\" must be NODE.PORT")));
    };
    let Some(&i) = index.get(node) else {
        let hint = closest(node, index.keys().copied());
        return Err(cx.err(
            Some(&near),
            format!("edge end \"{s}\": no node \"{node}\"{}", did_you_mean(&hint)),
        ));
    };
    let kind = &nodes[i].kind;
    let (names, what): (Vec<&str>, &str) = match dir {
        Dir::Input => (kind.inputs.iter().map(|p| p.name).collect(), "input"),
        Dir::Output => (kind.outputs.iter().map(|p| p.name).collect(), "output"),
    };
    match names.iter().position(|n| *n == port) {
        Some(p) => Ok((i, p)),
        None => {
            let list = if names.is_empty() {
                format!("it has no {what}s")
            } else {
                format!("its {what}s are {}", quoted_list(&names))
            };
            Err(cx.err(
                Some(&near),
                format!(
                    "edge end \"{s}\": node \"{node}\" ({}) has no {what} \"{port}\"; {list}",
                    kind.name
                ),
            ))
        }
    }
}

fn quoted_list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("\"{s}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

/// "; did you mean …? (known: …)" for a parameter name a kind does not have.
fn unknown_param_hint(name: &str, params: &[sharpy_runtime::ParamSpec]) -> String {
    let known: Vec<&str> = params.iter().map(|p| p.name).collect();
    if known.is_empty() {
        return ": this node kind takes no parameters".to_string();
    }
    format!(
        "{} (known: {})",
        did_you_mean(&closest(name, known.iter().copied())),
        known.join(", ")
    )
}

fn did_you_mean(c: &[&str]) -> String {
    if c.is_empty() {
        String::new()
    } else {
        format!("; did you mean {}?", quoted_list(c))
    }
}

/// Why a `--set` value is refused. The words name the value as typed and, where the parameter's
/// type is known, what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum OverrideValueError {
    /// The text is not RON.
    #[error("{raw:?} is not a valid value ({code}){}", expected_suffix(expected))]
    Syntax {
        /// The value as typed.
        raw: String,
        /// What the RON parser said.
        code: ron::Error,
        /// The parameter's type, where known.
        expected: Option<ParamKind>,
    },
    /// A bare word where a number, a bool or a list is expected (RON reads it as a unit value).
    #[error("{raw:?} is not a valid value{}", expected_suffix(expected))]
    BareWord {
        /// The value as typed.
        raw: String,
        /// The parameter's type, where known.
        expected: Option<ParamKind>,
    },
    /// RON that is not a parameter value (a map, bytes, a list of non-numbers…).
    #[error("{raw:?} is not a valid value ({source}){}", expected_suffix(expected))]
    Value {
        /// The value as typed.
        raw: String,
        /// What kind of value it is not.
        #[source]
        source: ValueError,
        /// The parameter's type, where known.
        expected: Option<ParamKind>,
    },
    /// A value of the right form that the parameter's declaration refuses (out of range, not one
    /// of the choices…).
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// `: expected KIND` where the kind is known.
fn expected_suffix(kind: &Option<ParamKind>) -> String {
    kind.as_ref().map_or(String::new(), |k| format!(": expected {k}"))
}

/// Parses an override value: RON, except that text-like parameters take a bare word as is.
fn override_value(raw: &str, kind: Option<&ParamKind>) -> Result<ParamValue, OverrideValueError> {
    let text_like = matches!(
        kind,
        Some(ParamKind::Str | ParamKind::Path | ParamKind::Choice(_))
    );
    if text_like && !raw.trim_start().starts_with('"') {
        return Ok(ParamValue::Str(raw.to_string()));
    }
    let expected = kind.cloned();
    let value: ron::Value = ron::from_str(raw).map_err(|e| OverrideValueError::Syntax {
        raw: raw.to_string(),
        code: e.code,
        expected: expected.clone(),
    })?;
    // RON reads a bare word as a unit value: say what was typed, not "no value".
    if matches!(value, ron::Value::Unit | ron::Value::Option(None))
        && !raw.trim().is_empty()
        && raw.trim() != "None"
        && raw.trim() != "()"
    {
        return Err(OverrideValueError::BareWord {
            raw: raw.to_string(),
            expected,
        });
    }
    param_value(&value).map_err(|source| OverrideValueError::Value {
        raw: raw.to_string(),
        source,
        expected,
    })
}

/// A cycle of non-delayed edges, as node indices in order, if there is one.
fn find_cycle(n: usize, edges: &[CheckedEdge]) -> Option<Vec<usize>> {
    let mut adj = vec![Vec::new(); n];
    for e in edges.iter().filter(|e| e.delay == 0) {
        adj[e.from.0].push(e.to.0);
    }
    // Iterative DFS with colours: 0 new, 1 on the stack, 2 done.
    let mut colour = vec![0u8; n];
    let mut parent = vec![usize::MAX; n];
    for root in 0..n {
        if colour[root] != 0 {
            continue;
        }
        let mut stack = vec![(root, 0usize)];
        colour[root] = 1;
        while let Some(&mut (v, ref mut next)) = stack.last_mut() {
            if let Some(&w) = adj[v].get(*next) {
                *next += 1;
                match colour[w] {
                    0 => {
                        colour[w] = 1;
                        parent[w] = v;
                        stack.push((w, 0));
                    }
                    1 => {
                        let mut cycle = vec![v];
                        let mut u = v;
                        while u != w {
                            u = parent[u];
                            cycle.push(u);
                        }
                        cycle.reverse();
                        return Some(cycle);
                    }
                    _ => {}
                }
            } else {
                colour[v] = 2;
                stack.pop();
            }
        }
    }
    None
}

impl CheckedGraph {
    /// A one-line summary: nodes, edges, feedback edges, threads.
    pub fn summary(&self) -> String {
        let feedback = self.edges.iter().filter(|e| e.delay > 0).count();
        let sources = self.nodes.iter().filter(|n| n.kind.is_source()).count();
        format!(
            "{}: ok — {} nodes ({} source{}), {} edges ({} feedback), {} thread{}, max_in_flight {}",
            self.file.display(),
            self.nodes.len(),
            sources,
            if sources == 1 { "" } else { "s" },
            self.edges.len(),
            feedback,
            self.threads,
            if self.threads == 1 { "" } else { "s" },
            self.max_in_flight
        )
    }

    /// Builds every node (in file order) and returns the runtime pipeline. Relative paths in
    /// parameters are resolved against the graph file's folder; sinks write into `out_dir`.
    pub fn instantiate(&self, out_dir: &Path) -> Result<PipelineSpec, GraphError> {
        let base_dir = self.file.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut nodes = Vec::with_capacity(self.nodes.len());
        for n in &self.nodes {
            let ctx = BuildContext {
                node_id: n.id.clone(),
                out_dir: out_dir.to_path_buf(),
                base_dir: base_dir.clone(),
            };
            let node = (n.kind.factory)(&ctx, &n.params).map_err(|e| {
                GraphError::new(
                    &self.file,
                    None,
                    format!("node \"{}\" ({}): {e}", n.id, n.kind.name),
                )
                .with_cause(e)
            })?;
            nodes.push(NodeInstance {
                id: n.id.clone(),
                kind: n.kind.name.to_string(),
                node,
                inputs: n.kind.inputs.clone(),
                outputs: n.kind.outputs.clone(),
            });
        }
        let edges = self
            .edges
            .iter()
            .map(|e| EdgeSpec {
                from: e.from,
                to: e.to,
                delay: e.delay,
                capacity: e.capacity,
            })
            .collect();
        Ok(PipelineSpec { nodes, edges })
    }
}
