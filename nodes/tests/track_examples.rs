//! Every graph in `examples/` passes `sharpy check`: kinds, ports, types, parameters, cycles.

use std::path::PathBuf;

#[test]
fn every_example_graph_checks() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let registry = sharpy_nodes::registry();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("examples folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 7,
        "expected the tracking graphs in {}",
        dir.display()
    );
    let mut failures = Vec::new();
    for f in &files {
        let res = sharpy_graph::load(f).and_then(|g| sharpy_graph::check(&g, f, &registry, &[]).map(|_| ()));
        if let Err(e) = res {
            failures.push(format!("{}: {e}", f.display()));
        }
    }
    assert!(
        failures.is_empty(),
        "graphs that fail `sharpy check`:\n{}",
        failures.join("\n")
    );
}
