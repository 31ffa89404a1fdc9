//! Every way a graph file can be wrong gets a message naming the problem and its place; valid
//! graphs pass and instantiate. Uses a registry of small test kinds.

use sharpy_graph::{GraphError, Override, Registry, check, parse_graph, to_dot};
use sharpy_runtime::{
    Flow, FrameContext, InputSpec, Inputs, Node, NodeError, NodeKind, OutputSpec, Outputs, ParamSpec,
    RunOptions, run,
};
use std::path::Path;

struct Frame;
struct Hands;
struct Dummy;
impl Node for Dummy {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        Ok(if ctx.frame >= 3 {
            Flow::EndOfStream
        } else {
            Flow::Continue
        })
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(
        NodeKind::new("synthetic", "test source", |_, p| {
            p.i64("frames")?;
            Ok(Box::new(Dummy))
        })
        .output(OutputSpec::of::<Frame>("frame", "frames"))
        .param(ParamSpec::int("frames", 120, 1, 1_000_000, "frames", "how many"))
        .param(ParamSpec::choice(
            "sequence",
            "tour",
            &["tour", "fist"],
            "which motion",
        ))
        .param(ParamSpec::float("distance", 0.5, 0.1, 3.0, "m", "hand distance")),
    )
    .expect("a new kind name");
    r.register(
        NodeKind::new("detect", "test detector", |_, _| Ok(Box::new(Dummy)))
            .input(InputSpec::required::<Frame>("frame", "frames"))
            .input(InputSpec::optional::<Hands>("previous", "feedback"))
            .output(OutputSpec::of::<Hands>("hands", "hands"))
            .output(OutputSpec::of::<Frame>("frame", "frames")),
    )
    .expect("a new kind name");
    r.register(
        NodeKind::new("match", "test matcher", |_, _| Ok(Box::new(Dummy)))
            .input(InputSpec::required::<Hands>("hands", "hands"))
            .output(OutputSpec::of::<Hands>("hands", "hands")),
    )
    .expect("a new kind name");
    r.register(
        NodeKind::new("sink", "test sink", |_, _| Ok(Box::new(Dummy)))
            .input(InputSpec::optional::<Hands>("hands", "hands")),
    )
    .expect("a new kind name");
    r
}

const GOOD: &str = r#"(
    threads: 2,
    max_in_flight: 4,
    nodes: [
        (id: "source", kind: "synthetic", params: { "frames": 3, "distance": 1 }),
        (id: "detect", kind: "detect"),
        (id: "match", kind: "match"),
        (id: "sink", kind: "sink"),
    ],
    edges: [
        (from: "source.frame", to: "detect.frame"),
        (from: "detect.hands", to: "match.hands"),
        (from: "match.hands", to: "sink.hands"),
        (from: "match.hands", to: "detect.previous", delay: 1),
    ],
)"#;

fn check_text(text: &str, overrides: &[Override]) -> Result<sharpy_graph::CheckedGraph, GraphError> {
    let file = Path::new("g.ron");
    let g = parse_graph(text, file)?;
    check(&g, file, &registry(), overrides)
}

fn err(text: &str) -> String {
    match check_text(text, &[]) {
        Ok(_) => panic!("graph unexpectedly valid:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_valid_graph_passes_runs_and_draws() {
    let g = check_text(GOOD, &[]).unwrap();
    assert!(g.summary().contains("4 nodes"), "{}", g.summary());
    assert!(g.summary().contains("1 feedback"));
    let dot = to_dot(&g);
    assert!(
        dot.contains("\"match\" -> \"detect\"") && dot.contains("style=dashed"),
        "{dot}"
    );
    let spec = g.instantiate(Path::new("/tmp")).unwrap();
    let report = run(spec, RunOptions::default());
    assert!(report.error.is_none(), "{:?}", report.error);
    assert_eq!(report.stats.frames, 3);
}

#[test]
fn syntax_errors_give_line_and_column() {
    let e = err("(\n  nodes: [\n    (id: \"a\" kind: \"sink\"),\n  ],\n)");
    assert!(e.starts_with("g.ron:3:"), "{e}");
    assert!(e.contains("syntax error"), "{e}");
}

#[test]
fn unknown_top_level_field() {
    let e = err(&GOOD.replacen("threads: 2,", "threads: 2,\n    thread: 1,", 1));
    assert!(e.contains("thread") && e.contains("g.ron:3:"), "{e}");
}

#[test]
fn duplicate_node_id() {
    let e = err(&GOOD.replace(
        r#"(id: "sink", kind: "sink"),"#,
        r#"(id: "sink", kind: "sink"), (id: "match", kind: "sink"),"#,
    ));
    assert!(e.contains("duplicate node id \"match\""), "{e}");
}

#[test]
fn unknown_kind_suggests_the_closest() {
    let e = err(&GOOD.replace(r#"kind: "detect""#, r#"kind: "detekt""#));
    assert!(
        e.contains("unknown kind \"detekt\"") && e.contains("did you mean \"detect\""),
        "{e}"
    );
}

#[test]
fn names_too_long_to_be_typos_get_no_suggestion() {
    // Found by libFuzzer: the suggestion's edit distance costs the product of the lengths, and a
    // graph under the 1 MiB limit took `sharpy check` ten minutes (a 300,000-character edge end
    // against 3000 node ids of 200 characters). Names over 64 characters get no suggestion.
    let long = "k".repeat(100);
    let e = err(&GOOD.replace(r#"kind: "detect""#, &format!(r#"kind: "{long}""#)));
    assert!(e.contains("unknown kind") && !e.contains("did you mean"), "{e}");
    let ids: String = (0..3000)
        .map(|i| format!(r#"(id: "{}{i}", kind: "sink"), "#, "n".repeat(120)))
        .collect();
    let graph = GOOD
        .replace(
            r#"(id: "sink", kind: "sink"),"#,
            &format!(r#"(id: "sink", kind: "sink"), {ids}"#),
        )
        .replace(
            r#"to: "match.hands")"#,
            &format!(r#"to: "{}.hands")"#, "n".repeat(128)),
        );
    let e = err(&graph);
    assert!(e.contains("no node") && !e.contains("did you mean"), "{e}");
    // Short typos still get their suggestion.
    let e = err(&GOOD.replace(r#"kind: "detect""#, r#"kind: "detekt""#));
    assert!(e.contains("did you mean \"detect\""), "{e}");
}

#[test]
fn a_name_over_the_limit_is_refused_with_a_short_message() {
    // A 300,000-character name would otherwise be quoted whole in the error line.
    let long = "k".repeat(300_000);
    let cases = [
        GOOD.replace(r#"kind: "detect""#, &format!(r#"kind: "{long}""#)),
        GOOD.replace(r#"id: "detect""#, &format!(r#"id: "{long}""#)),
        GOOD.replace(r#"to: "match.hands")"#, &format!(r#"to: "{long}.hands")"#)),
        GOOD.replace(
            r#"(id: "sink", kind: "sink")"#,
            &format!(r#"(id: "sink", kind: "sink", params: {{"{long}": 1}})"#),
        ),
    ];
    for (graph, what) in cases
        .iter()
        .zip(["node kind", "node id", "edge end", "parameter name"])
    {
        assert_ne!(graph, GOOD, "the case for {what} changed nothing");
        let e = err(graph);
        assert!(
            e.contains(&format!("{what} \"kkkk")) && e.contains("characters long, over the limit of"),
            "{what}: {e}"
        );
        assert!(e.len() < 300, "{what}: an error of {} bytes", e.len());
        // The file's line is still named.
        assert!(e.contains(".ron:"), "{e}");
    }
    let o: Override = format!("detect.{long}=1").parse().expect("an override parses");
    let e = check_text(GOOD, &[o]).expect_err("refused").to_string();
    assert!(e.contains("--set parameter \"kkkk") && e.len() < 300, "{e}");
}

#[test]
fn unknown_node_or_port_in_an_edge() {
    let e = err(&GOOD.replace(r#"to: "match.hands")"#, r#"to: "mach.hands")"#));
    assert!(e.contains("no node \"mach\"") && e.contains("\"match\""), "{e}");
    let e = err(&GOOD.replace(r#"to: "match.hands")"#, r#"to: "match.hand")"#));
    assert!(
        e.contains("has no input \"hand\"") && e.contains("\"hands\""),
        "{e}"
    );
    let e = err(&GOOD.replace(r#"from: "source.frame""#, r#"from: "source.frames""#));
    assert!(e.contains("has no output \"frames\""), "{e}");
    let e = err(&GOOD.replace(r#"from: "source.frame""#, r#"from: "source""#));
    assert!(e.contains("must be NODE.PORT"), "{e}");
}

#[test]
fn two_edges_into_one_input() {
    let e = err(&GOOD.replace(
        r#"(from: "match.hands", to: "sink.hands"),"#,
        r#"(from: "match.hands", to: "sink.hands"), (from: "detect.hands", to: "sink.hands"),"#,
    ));
    assert!(e.contains("input \"sink.hands\" has two edges"), "{e}");
}

#[test]
fn required_input_left_unconnected() {
    let e = err(&GOOD.replace(r#"(from: "detect.hands", to: "match.hands"),"#, ""));
    assert!(
        e.contains("input \"hands\" of \"match\" (match) is required but not connected"),
        "{e}"
    );
}

#[test]
fn port_type_mismatch_names_both_ends() {
    let e = err(&GOOD.replace(
        r#"(from: "detect.hands", to: "match.hands"),"#,
        r#"(from: "source.frame", to: "match.hands"),"#,
    ));
    assert!(
        e.contains("\"match.hands\" expects Hands but \"source.frame\" carries Frame"),
        "{e}"
    );
}

#[test]
fn a_cycle_without_delay_names_its_nodes() {
    let e = err(&GOOD.replace("delay: 1", "delay: 0"));
    assert!(
        e.contains("cycle without a delay: detect -> match -> detect"),
        "{e}"
    );
}

#[test]
fn unknown_mistyped_and_out_of_range_parameters() {
    let e = err(&GOOD.replace(r#""frames": 3"#, r#""framez": 3"#));
    assert!(
        e.contains("node \"source\": parameter \"framez\": unknown parameter"),
        "{e}"
    );
    let e = err(&GOOD.replace(r#""frames": 3"#, r#""frames": "three""#));
    assert!(e.contains("parameter \"frames\": expected int"), "{e}");
    let e = err(&GOOD.replace(r#""frames": 3"#, r#""frames": 0"#));
    assert!(e.contains("parameter \"frames\": 0 is out of range"), "{e}");
    let e = err(&GOOD.replace(r#""distance": 1"#, r#""distance": 7.5"#));
    assert!(
        e.contains("\"distance\": 7.5 is out of range: expected float in [0.1, 3]"),
        "{e}"
    );
    let e = err(&GOOD.replace(
        r#"(id: "detect", kind: "detect")"#,
        r#"(id: "detect", kind: "detect", params: { "x": 1 })"#,
    ));
    assert!(e.contains("takes no parameters"), "{e}");
}

#[test]
fn threads_and_in_flight_ranges() {
    assert!(err(&GOOD.replace("threads: 2", "threads: 0")).contains("threads"));
    assert!(err(&GOOD.replace("max_in_flight: 4", "max_in_flight: 0")).contains("max_in_flight"));
    assert!(err("(nodes: [])").contains("no nodes"));
    assert!(err(r#"(nodes: [(id: "s", kind: "sink")])"#).contains("no source"));
}

#[test]
fn overrides_are_checked_like_the_file() {
    let set = |s: &str| vec![s.parse::<Override>().unwrap()];
    let g = check_text(GOOD, &set("source.frames=7")).unwrap();
    assert_eq!(g.nodes[0].params.i64("frames").unwrap(), 7);
    let g = check_text(GOOD, &set("source.sequence=fist")).unwrap();
    assert_eq!(g.nodes[0].params.str("sequence").unwrap(), "fist");
    let e = check_text(GOOD, &set("source.frames=-1"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--set source.frames=-1: -1 is out of range"), "{e}");
    let e = check_text(GOOD, &set("source.sequence=ball"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not one of"), "{e}");
    let e = check_text(GOOD, &set("sorce.frames=1")).unwrap_err().to_string();
    assert!(e.contains("no node \"sorce\"") && e.contains("\"source\""), "{e}");
    assert!("nodot=1".parse::<Override>().is_err());
    assert!("a.b".parse::<Override>().is_err());
}

#[test]
fn no_input_panics() {
    // Mutations of a valid graph: truncations and byte edits must all give errors or pass.
    let bytes = GOOD.as_bytes();
    for cut in (0..bytes.len()).step_by(7) {
        let text = String::from_utf8_lossy(&bytes[..cut]);
        let _ = check_text(&text, &[]);
    }
    for i in (0..bytes.len()).step_by(5) {
        for c in [b'(', b')', b'"', b'.', b'1', b':', b'x'] {
            let mut m = bytes.to_vec();
            m[i] = c;
            let _ = check_text(&String::from_utf8_lossy(&m), &[]);
        }
    }
}

#[test]
fn a_kind_name_is_registered_once() {
    let mut r = registry();
    let again = NodeKind::new("sink", "another sink", |_, _| Ok(Box::new(Dummy)));
    let err = r.register(again).map(|_| ()).expect_err("refused");
    assert_eq!(err, sharpy_graph::DuplicateKind("sink"));
    assert!(err.to_string().contains("\"sink\" is registered twice"), "{err}");
    assert_eq!(
        r.get("sink").map(|k| k.doc),
        Some("test sink"),
        "the first kind stays"
    );
}

#[test]
fn a_kind_left_out_of_the_build_says_why() {
    let mut r = registry();
    r.note_absent("network", "built without the learned detector");
    let file = Path::new("g.ron");
    let g = parse_graph(r#"(nodes: [(id: "net", kind: "network")], edges: [])"#, file).expect("parses");
    let e = check(&g, file, &r, &[])
        .map(|_| ())
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("node \"net\": kind \"network\" is not in this build: built without the learned detector"),
        "{e}"
    );
}

#[test]
fn every_set_error_names_the_set_and_what_is_wrong() {
    let set = |s: &str| vec![s.parse::<Override>().expect("NODE.PARAM=VALUE")];
    let err = |s: &str| check_text(GOOD, &set(s)).map(|_| ()).expect_err(s).to_string();
    // A misspelt parameter, bare or quoted value: the name is the problem, not the value.
    for s in ["source.frams=5", "source.frams=\"5\"", "source.frams=lm"] {
        let e = err(s);
        assert!(
            e.contains(&format!("--set {s}"))
                && e.contains("has no parameter \"frams\"")
                && e.contains("did you mean \"frames\""),
            "{e}"
        );
        assert!(!e.contains("not a valid value"), "{e}");
    }
    // A value that is not one: the word typed, and what the parameter takes.
    let e = err("source.frames=abc");
    assert!(
        e.contains("\"abc\" is not a valid value") && e.contains("expected int"),
        "{e}"
    );
    assert!(!e.contains("no value given"), "{e}");
    let e = err("source.frames=");
    assert!(
        e.contains("--set source.frames=") && e.contains("expected int"),
        "{e}"
    );
    // Out of range and not a choice: named as the --set, not as the node's line in the file.
    let e = err("source.frames=0");
    assert!(
        e.contains("--set source.frames=0") && e.contains("out of range"),
        "{e}"
    );
    let e = err("source.sequence=ball");
    assert!(
        e.contains("--set source.sequence=ball") && e.contains("not one of"),
        "{e}"
    );
    // An unknown node.
    let e = err("sorce.frames=1");
    assert!(
        e.contains("no node \"sorce\"") && e.contains("did you mean \"source\""),
        "{e}"
    );
    // Malformed: no '=', no '.', empty names.
    for s in ["source.frames", "frames=1", ".frames=1", "source.=1"] {
        let e = s.parse::<Override>().expect_err(s).to_string();
        assert!(
            e.contains(&format!("--set {s:?}")) && e.contains("NODE.PARAM=VALUE")
                || e.contains("must not be empty"),
            "{e}"
        );
    }
    // The file's own misspelt parameter gets the same suggestion.
    let e = check_text(&GOOD.replace("\"frames\": 3", "\"frams\": 3"), &[])
        .map(|_| ())
        .expect_err("misspelt in the file")
        .to_string();
    assert!(
        e.contains("\"frams\"") && e.contains("did you mean \"frames\""),
        "{e}"
    );
}
