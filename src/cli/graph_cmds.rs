//! `sharpy check`, `sharpy dot` and `sharpy nodes`: look at a graph or the node kinds without
//! running anything.

use anyhow::{Result, bail};
use sharpy_graph::{CheckedGraph, Override, Registry};
use sharpy_runtime::NodeKind;
use std::fmt::Write as _;
use std::path::Path;

/// Loads and checks a graph file with overrides.
pub fn load_checked(path: &Path, set: &[Override], registry: &Registry) -> Result<CheckedGraph> {
    let graph = sharpy_graph::load(path)?;
    Ok(sharpy_graph::check(&graph, path, registry, set)?)
}

/// `sharpy check GRAPH`: the graph's structure, then every node built as `run` builds it, so
/// that the models, recordings and other files its parameters name are opened and read (a
/// missing or malformed one is an error here too). Nothing is started and no file is written.
pub fn check(path: &Path, set: &[Override]) -> Result<()> {
    let checked = load_checked(path, set, &sharpy_nodes::registry())?;
    checked.instantiate(&super::run::default_out_dir(path))?;
    println!("{}", checked.summary());
    Ok(())
}

/// `sharpy dot GRAPH`.
pub fn dot(path: &Path) -> Result<()> {
    let checked = load_checked(path, &[], &sharpy_nodes::registry())?;
    print!("{}", sharpy_graph::to_dot(&checked));
    Ok(())
}

/// `sharpy nodes [KIND]`.
pub fn nodes(kind: Option<&str>) -> Result<()> {
    let registry = sharpy_nodes::registry();
    match kind {
        Some(name) => match registry.get(name) {
            Some(k) => print!("{}", describe(k)),
            None => {
                let c = registry.closest(name);
                if c.is_empty() {
                    bail!("unknown node kind \"{name}\" (run `sharpy nodes` for the list)");
                }
                bail!("unknown node kind \"{name}\"; did you mean {}?", c.join(", "));
            }
        },
        None => {
            for k in registry.kinds() {
                print!("{}", describe(k));
                println!();
            }
        }
    }
    Ok(())
}

/// A kind's documentation: ports with types, parameters with type, default, unit and doc.
pub fn describe(k: &NodeKind) -> String {
    let mut s = format!("{} — {}\n", k.name, k.doc);
    if !k.inputs.is_empty() {
        s += "  inputs:\n";
        for p in &k.inputs {
            let req = if p.required { "" } else { " (optional)" };
            let _ = writeln!(s, "    {:<14} {:<14} {}{req}", p.name, p.ty.name(), p.doc);
        }
    }
    if !k.outputs.is_empty() {
        s += "  outputs:\n";
        for p in &k.outputs {
            let _ = writeln!(s, "    {:<14} {:<14} {}", p.name, p.ty.name(), p.doc);
        }
    }
    if !k.params.is_empty() {
        s += "  params:\n";
        for p in &k.params {
            let default = p
                .default
                .as_ref()
                .map_or("required".to_string(), |d| format!("= {d}"));
            let unit = if p.unit.is_empty() {
                String::new()
            } else {
                format!(" [{}]", p.unit)
            };
            let _ = writeln!(s, "    {:<18} {} {default}{unit} — {}", p.name, p.kind, p.doc);
        }
    }
    s
}
