//! End-to-end tests of the `sharpy` command: graph checks with their messages and exit codes,
//! DOT, node listing, the model commands, and runs of the example graphs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sharpy(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sharpy"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the sharpy binary runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_graph(dir: &Path, body: &str) -> String {
    let path = dir.join("graph.ron");
    std::fs::write(&path, body).unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn every_example_graph_passes_check() {
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut n = 0;
    for entry in std::fs::read_dir(&examples).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let o = sharpy(&["check", &path.to_string_lossy()]);
            assert!(o.status.success(), "{}: {}", path.display(), text(&o));
            assert!(text(&o).contains("ok"), "{}", text(&o));
            n += 1;
        }
    }
    assert!(n >= 1);
}

#[test]
fn check_reports_problems_with_place_and_exit_code() {
    let dir = tmp("check");
    let cases = [
        ("(\n nodes: [\n  (id: \"a\" kind: \"null\"),\n ],\n)", "graph.ron:3:"),
        ("(nodes: [(id: \"a\", kind: \"nul\")])", "did you mean \"null\""),
        (
            "(nodes: [(id: \"p\", kind: \"passthrough\"), (id: \"n\", kind: \"null\")], edges: [(from: \"p.frame\", to: \"n.frame\")])",
            "input \"frame\" of \"p\" (passthrough) is required but not connected",
        ),
        (
            "(nodes: [(id: \"n\", kind: \"null\", params: { \"speed\": 2 })])",
            "parameter \"speed\": unknown parameter",
        ),
    ];
    for (graph, expect) in cases {
        let path = write_graph(&dir, graph);
        let o = sharpy(&["check", &path]);
        assert!(!o.status.success(), "should fail: {graph}");
        assert!(text(&o).contains(expect), "expected {expect:?} in {}", text(&o));
        assert!(!text(&o).contains("panicked"), "{}", text(&o));
        let o = sharpy(&["run", &path, "--out", &dir.join("out").to_string_lossy()]);
        assert!(!o.status.success());
        assert!(text(&o).contains(expect), "run runs the same checks: {}", text(&o));
    }
    let o = sharpy(&["check", "does/not/exist.ron"]);
    assert!(!o.status.success() && text(&o).contains("does/not/exist.ron"), "{}", text(&o));
}

#[test]
fn nodes_lists_every_kind_with_documented_parameters() {
    let o = sharpy(&["nodes"]);
    assert!(o.status.success());
    let listing = text(&o);
    for kind in sharpy_nodes::registry().kinds() {
        assert!(listing.contains(&format!("{} — ", kind.name)), "{} missing", kind.name);
        assert!(!kind.doc.is_empty(), "{} has no doc", kind.name);
        for p in &kind.params {
            assert!(!p.doc.is_empty(), "{}.{} has no doc", kind.name, p.name);
        }
        for p in &kind.inputs {
            assert!(!p.doc.is_empty(), "{}.{} has no doc", kind.name, p.name);
        }
    }
    let o = sharpy(&["nodes", "pasthrough"]);
    assert!(!o.status.success() && text(&o).contains("passthrough"));
}

#[test]
fn model_export_and_pose_agree_between_builtin_and_its_npz() {
    let dir = tmp("model");
    let npz = dir.join("hand.npz");
    let o = sharpy(&["model", "export", "--builtin", "--out", &npz.to_string_lossy()]);
    assert!(o.status.success(), "{}", text(&o));
    let params = dir.join("p.json");
    let mut pose = vec![0.0f64; 48];
    pose[0] = 0.3;
    pose[5] = 0.8;
    pose[14] = 0.4;
    std::fs::write(
        &params,
        serde_json::json!({"pose": pose, "betas": [0.5, 0, 0, 0, 0, 0, 0, 0, 0, 0], "trans": [0.0, 0.0, 0.5]}).to_string(),
    )
    .unwrap();
    let a = dir.join("a.json");
    let b = dir.join("b.json");
    let p = params.to_string_lossy().into_owned();
    let o = sharpy(&["model", "pose", "--builtin", "--params", &p, "--out", &a.to_string_lossy()]);
    assert!(o.status.success(), "{}", text(&o));
    let o = sharpy(&["model", "pose", "--model", &npz.to_string_lossy(), "--params", &p, "--out", &b.to_string_lossy()]);
    assert!(o.status.success(), "{}", text(&o));
    let ja: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&a).unwrap()).unwrap();
    let jb: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&b).unwrap()).unwrap();
    assert_eq!(ja, jb);
    assert_eq!(ja["keypoints"].as_array().unwrap().len(), 21);
    assert_eq!(ja["vertices"].as_array().unwrap().len(), 1424);
    let ply = dir.join("hand.ply");
    let o = sharpy(&["model", "export", "--builtin", "--colors", "--out", &ply.to_string_lossy()]);
    assert!(o.status.success() && dir.join("hand.labels.ply").exists(), "{}", text(&o));
    let o = sharpy(&["model", "pose", "--builtin", "--params", "missing.json", "--out", &a.to_string_lossy()]);
    assert!(!o.status.success() && text(&o).contains("missing.json"));
}
