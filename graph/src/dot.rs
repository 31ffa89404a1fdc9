//! Graphviz DOT view of a checked graph: nodes with their kinds, edges labelled by ports and
//! types, feedback (delayed) edges dashed.

use crate::check::CheckedGraph;

/// The graph in DOT.
pub fn to_dot(g: &CheckedGraph) -> String {
    let mut s = String::from(
        "digraph sharpy {\n  rankdir=LR;\n  node [shape=box, style=rounded, fontname=\"Helvetica\"];\n",
    );
    for n in &g.nodes {
        s += &format!(
            "  {} [label=\"{}\\n({})\"];\n",
            quote(&n.id),
            escape(&n.id),
            escape(n.kind.name)
        );
    }
    for e in &g.edges {
        let from = &g.nodes[e.from.0];
        let to = &g.nodes[e.to.0];
        let out = &from.kind.outputs[e.from.1];
        let inp = &to.kind.inputs[e.to.1];
        let label = format!(
            "{} → {}\\n{}",
            escape(out.name),
            escape(inp.name),
            escape(&out.ty.name())
        );
        let style = if e.delay > 0 {
            format!(", style=dashed, constraint=false, xlabel=\"delay {}\"", e.delay)
        } else {
            String::new()
        };
        s += &format!(
            "  {} -> {} [label=\"{}\"{style}];\n",
            quote(&from.id),
            quote(&to.id),
            label
        );
    }
    s += "}\n";
    s
}

fn quote(id: &str) -> String {
    format!("\"{}\"", escape(id))
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}
