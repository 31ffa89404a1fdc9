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
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("creating the test folder");
    dir
}

fn write_graph(dir: &Path, body: &str) -> String {
    let path = dir.join("graph.ron");
    std::fs::write(&path, body).expect("writing a test file");
    path.to_string_lossy().into_owned()
}

#[test]
fn every_example_graph_passes_check() {
    // The example graphs, and the measurement graphs the tools/ scripts run.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (dir, at_least) in [(root.join("examples"), 10), (root.join("tools/graphs"), 1)] {
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "ron") {
                // `check` opens the recordings a graph names: those that read one get a fixture.
                let graph = std::fs::read_to_string(&path).unwrap();
                let fixture = if graph.contains("kind: \"folder\"") {
                    Some(root.join("tests/fixtures/h2o_tiny"))
                } else if graph.contains("kind: \"mcap_reader\"") {
                    Some(root.join("tests/fixtures/mcap/ros2_cdr.mcap"))
                } else if graph.contains("kind: \"realsense_bag\"") {
                    Some(root.join("tests/fixtures/realsense/tour_bz2.bag"))
                } else {
                    None
                };
                let set = fixture.map(|f| format!("source.path={}", f.display()));
                let mut args = vec!["check".to_string(), path.to_string_lossy().into_owned()];
                args.extend(set.into_iter().flat_map(|s| ["--set".to_string(), s]));
                let args: Vec<&str> = args.iter().map(String::as_str).collect();
                let o = sharpy(&args);
                assert!(o.status.success(), "{}: {}", path.display(), text(&o));
                assert!(text(&o).contains("ok"), "{}", text(&o));
                n += 1;
            }
        }
        assert!(n >= at_least, "{}: {n} graphs", dir.display());
    }
}

#[test]
fn check_reports_problems_with_place_and_exit_code() {
    let dir = tmp("check");
    let cases = [
        (
            "(\n nodes: [\n  (id: \"a\" kind: \"null\"),\n ],\n)",
            "graph.ron:3:",
        ),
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
        assert!(
            text(&o).contains(expect),
            "run runs the same checks: {}",
            text(&o)
        );
    }
    // The files a graph's parameters name are opened by `check` as by `run`: a missing
    // recording or model is reported with its node and path, before anything runs.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let folder_graph = root.join("examples/track_folder.ron");
    let o = sharpy(&["check", &folder_graph.to_string_lossy()]);
    assert!(
        !o.status.success()
            && text(&o).contains("node \"source\" (folder)")
            && text(&o).contains("recording"),
        "{}",
        text(&o)
    );
    let missing_model = format!("network.model={}", dir.join("no-such-model.onnx").display());
    let o = sharpy(&[
        "check",
        &root.join("examples/track_learned.ron").to_string_lossy(),
        "--set",
        &missing_model,
    ]);
    assert!(
        !o.status.success() && text(&o).contains("no-such-model.onnx") && text(&o).contains("\"network\""),
        "{}",
        text(&o)
    );
    let o = sharpy(&["check", "does/not/exist.ron"]);
    assert!(
        !o.status.success() && text(&o).contains("does/not/exist.ron"),
        "{}",
        text(&o)
    );
}

#[test]
fn nodes_lists_every_kind_with_documented_parameters() {
    let o = sharpy(&["nodes"]);
    assert!(o.status.success());
    let listing = text(&o);
    for kind in sharpy_nodes::registry().kinds() {
        assert!(
            listing.contains(&format!("{} — ", kind.name)),
            "{} missing",
            kind.name
        );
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
    let o = sharpy(&[
        "model",
        "pose",
        "--builtin",
        "--params",
        &p,
        "--out",
        &a.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = sharpy(&[
        "model",
        "pose",
        "--model",
        &npz.to_string_lossy(),
        "--params",
        &p,
        "--out",
        &b.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let ja: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&a).unwrap()).unwrap();
    let jb: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&b).unwrap()).unwrap();
    assert_eq!(ja, jb);
    assert_eq!(ja["keypoints"].as_array().unwrap().len(), 21);
    assert_eq!(ja["vertices"].as_array().unwrap().len(), 1424);
    let ply = dir.join("hand.ply");
    let o = sharpy(&[
        "model",
        "export",
        "--builtin",
        "--colors",
        "--out",
        &ply.to_string_lossy(),
    ]);
    assert!(
        o.status.success() && dir.join("hand.labels.ply").exists(),
        "{}",
        text(&o)
    );
    let o = sharpy(&[
        "model",
        "pose",
        "--builtin",
        "--params",
        "missing.json",
        "--out",
        &a.to_string_lossy(),
    ]);
    assert!(!o.status.success() && text(&o).contains("missing.json"));
}

/// A short, small version of a tracking graph, as arguments for `sharpy run`.
fn small_track_args(graph: &str, out: &Path, threads: &str) -> Vec<String> {
    [
        "run",
        graph,
        "--quiet",
        "--threads",
        threads,
        "--set",
        "source.frames=24",
        "--set",
        "source.width=320",
        "--set",
        "source.height=240",
        "--set",
        "overlay.every=100",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.to_string_lossy().into_owned()])
    .collect()
}

#[test]
fn the_pipeline_is_bit_identical_on_one_and_two_threads() {
    assert_bit_identical("examples/track_synthetic.ron", &[], &[]);
    #[cfg(feature = "network")]
    assert_bit_identical("examples/track_learned.ron", &[], &[]);
}

#[test]
fn two_hands_fitted_at_once_give_the_results_of_fitting_them_in_turn() {
    // Both hands side by side, one passing in front of the other: the refine node fits them on
    // two threads unless told not to, which must change nothing.
    let both = ["source.side=both", "source.sequence=crossing"];
    assert_bit_identical(
        "examples/track_synthetic.ron",
        &both,
        &["refine.parallel_hands=false"],
    );
}

/// `graph`, shortened and with the `--set` assignments `set`, gives byte-identical results.jsonl
/// on 1 thread (with `serial` set too), 2 threads, and 2 again.
fn assert_bit_identical(graph: &str, set: &[&str], serial: &[&str]) {
    let name = graph.trim_start_matches("examples/").trim_end_matches(".ron");
    let dir = tmp(&format!("determinism_{name}_{}", set.len()));
    let mut results = Vec::new();
    for (i, threads) in ["1", "2", "2"].iter().enumerate() {
        let out = dir.join(format!("run{i}"));
        let mut args = small_track_args(graph, &out, threads);
        let only_first: &[&str] = if i == 0 { serial } else { &[] };
        for a in set.iter().chain(only_first) {
            args.extend(["--set".to_string(), a.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = sharpy(&args);
        assert!(o.status.success(), "{}", text(&o));
        let jsonl = std::fs::read(out.join("results.jsonl")).expect("reading the run's results");
        assert_eq!(jsonl.iter().filter(|&&b| b == b'\n').count(), 24);
        assert!(out.join("stats.json").exists());
        results.push(jsonl);
    }
    if set.contains(&"source.side=both") {
        let text = String::from_utf8_lossy(&results[0]);
        let fitted = |side: &str| {
            text.matches(&format!("\"side\":\"{side}\",\"status\":\"tracking\""))
                .count()
        };
        assert!(
            fitted("left") > 12 && fitted("right") > 12,
            "both hands should be tracked"
        );
    }
    assert!(results[0] == results[1], "{graph} {set:?}: 1 vs 2 threads differ");
    assert!(
        results[1] == results[2],
        "{graph} {set:?}: two runs on 2 threads differ"
    );
}

#[test]
fn ctrl_c_stops_cleanly_and_keeps_complete_results() {
    let dir = tmp("interrupt");
    let out = dir.join("out");
    let mut args = small_track_args("examples/track_synthetic.ron", &out, "2");
    args.iter_mut().for_each(|a| {
        if a == "source.frames=24" {
            *a = "source.frames=100000".to_string();
        }
    });
    let child = Command::new(env!("CARGO_BIN_EXE_sharpy"))
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until some results exist, then interrupt.
    let results = out.join("results.jsonl");
    let start = std::time::Instant::now();
    while std::fs::metadata(&results).map_or(true, |m| m.len() < 2000) {
        assert!(start.elapsed().as_secs() < 120, "no results after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let o = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("sharpy did not stop within 60 s of Ctrl-C")
        .unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert!(text(&o).contains("interrupted after"), "{}", text(&o));
    let body = std::fs::read_to_string(&results).unwrap();
    assert!(body.ends_with('\n'), "the last line is complete");
    for (i, line) in body.lines().enumerate() {
        let row: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(row["frame"].as_u64(), Some(i as u64));
    }
    assert!(out.join("stats.json").exists());
}

/// The graphs for real recordings run end to end on the committed fixtures (with the colour-rule
/// test detector in place of a trained model) and write every output they promise.
#[test]
#[cfg(feature = "network")]
fn recording_graphs_run_on_a_folder_and_on_mcap_files() {
    let detector = "detection/tests/fixtures/detector_dense.onnx";
    // (graph, recording, its MCAP, overlays of the 3 frames: every frame for a folder, a preview
    // of every 30th frame, i.e. frame 0, for an MCAP recording)
    let cases = [
        ("track_folder", "tests/fixtures/h2o_tiny", "recording.mcap", 3),
        (
            "track_mcap",
            "tests/fixtures/mcap/foxglove_protobuf.mcap",
            "tracked.mcap",
            1,
        ),
        (
            "track_mcap",
            "tests/fixtures/mcap/ros2_cdr.mcap",
            "tracked.mcap",
            1,
        ),
    ];
    for (k, (graph, input, mcap, want_overlays)) in cases.iter().enumerate() {
        let out = tmp(&format!("recording{k}"));
        let o = sharpy(&[
            "run",
            &format!("examples/{graph}.ron"),
            "--quiet",
            "--out",
            &out.to_string_lossy(),
            "--set",
            &format!("source.path={input}"),
            "--set",
            &format!("network.model={detector}"),
        ]);
        assert!(o.status.success(), "{graph} on {input}: {}", text(&o));
        let rows = std::fs::read_to_string(out.join("results.jsonl")).expect("results.jsonl");
        assert_eq!(rows.lines().count(), 3, "{graph} on {input}: one row per frame");
        for file in [*mcap, "stats.json"] {
            assert!(out.join(file).is_file(), "{graph} on {input}: no {file}");
        }
        let overlays = std::fs::read_dir(out.join("overlay"))
            .expect("overlay folder")
            .count();
        assert_eq!(overlays, *want_overlays, "{graph} on {input}: overlays");
    }
    // A missing recording is refused before anything runs, naming the path.
    let o = sharpy(&[
        "run",
        "examples/track_folder.ron",
        "--quiet",
        "--set",
        "source.path=/nonexistent/rec",
    ]);
    assert!(
        !o.status.success() && text(&o).contains("/nonexistent/rec"),
        "{}",
        text(&o)
    );
}

#[cfg(feature = "network")]
#[test]
fn the_calibration_graph_writes_a_calibration_the_network_node_accepts() {
    let dir = tmp("calibration");
    let out = dir.join("run");
    let args = [
        "run",
        "examples/calibrate_detector.ron",
        "--quiet",
        "--set",
        "source.frames=12",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = sharpy(&args);
    assert!(o.status.success(), "{}", text(&o));
    let file = out.join("detector.calibration.json");
    let c: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let eps = c["eps_2d"].as_f64().unwrap();
    assert!(eps > 0.0 && eps < 3.0, "{c}");
    assert!(c["measurement"]["segments"].as_u64().unwrap() > 12, "{c}");
    // It was measured for the shipped model, so the network node takes it as its calibration.
    let graph = std::fs::read_to_string("examples/track_learned.ron").unwrap();
    let body = graph.replace(
        r#"(id: "network", kind: "network"),"#,
        &format!(
            r#"(id: "network", kind: "network", params: {{"calibration": {:?}}}),"#,
            file.to_str().unwrap()
        ),
    );
    let track = write_graph(&dir, &body);
    let o = sharpy(&[
        "run",
        &track,
        "--set",
        "source.frames=3",
        "--out",
        dir.join("track").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("calibrated: eps_2d {eps:.4}")),
        "{}",
        text(&o)
    );
    // The oracle has no model to calibrate.
    let graph = std::fs::read_to_string("examples/calibrate_detector.ron").unwrap();
    let body = graph
        .replace(
            r#"(id: "network", kind: "network", params: {"calibration": "none"}),"#,
            r#"(id: "network", kind: "oracle"),"#,
        )
        .replace(
            r#"        (from: "network.hands", to: "network.previous", delay: 1),"#,
            "",
        );
    let oracle = write_graph(&dir, &body);
    let o = sharpy(&[
        "run",
        &oracle,
        "--quiet",
        "--set",
        "source.frames=2",
        "--out",
        dir.join("oracle").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("calibrate a learned detector"), "{}", text(&o));
}

/// Runs `sharpy ARGS` with its address space capped at 1 GiB (`ulimit -v`): an input that made
/// it allocate past that would abort it instead of giving the clean error the caller expects.
fn sharpy_within_a_gibibyte(args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_sharpy"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("sh runs")
}

#[test]
fn allocation_bombs_are_refused_with_a_clear_error_within_a_gibibyte() {
    let dir = tmp("bombs");
    let expect = |args: &[&str], want: &str| {
        let o = sharpy_within_a_gibibyte(args);
        let t = text(&o);
        assert!(
            !o.status.success() && t.contains(want),
            "{args:?}: expected {want:?} in {t}"
        );
        assert!(!t.contains("panicked") && !t.contains("memory allocation"), "{t}");
    };
    // A graph nested 10^5 deep, one of 10^6 nodes (a 30 MB file), one of 5000 nodes.
    let deep = dir.join("deep.ron");
    let nest = 100_000;
    std::fs::write(
        &deep,
        format!(
            "(nodes: [(id: \"a\", kind: \"null\", params: {{\"x\": {}{}}})])",
            "[".repeat(nest),
            "]".repeat(nest)
        ),
    )
    .unwrap();
    expect(&["check", &deep.to_string_lossy()], "nested deeper than");
    let nodes = |n: usize| {
        let list: Vec<String> = (0..n)
            .map(|i| format!("(id: \"n{i}\", kind: \"null\")"))
            .collect();
        format!("(nodes: [{}])", list.join(","))
    };
    let huge = dir.join("huge.ron");
    std::fs::write(&huge, nodes(1_000_000)).unwrap();
    expect(
        &["check", &huge.to_string_lossy()],
        "larger than the 1024 KiB accepted",
    );
    let many = dir.join("many.ron");
    std::fs::write(&many, nodes(5000)).unwrap();
    expect(&["check", &many.to_string_lossy()], "more than the 4096 accepted");

    // An .npz entry that inflates to 100 MB of zeros, and an .npy shape of 10^12 elements.
    let npz = |name: &str, entries: &[(&str, Vec<u8>)]| {
        let path = dir.join(name);
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        let deflated =
            zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (entry, data) in entries {
            zip.start_file(*entry, deflated).unwrap();
            std::io::Write::write_all(&mut zip, data).unwrap();
        }
        zip.finish().unwrap();
        path.to_string_lossy().into_owned()
    };
    let npy = |shape: &str, body: usize| {
        let header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(header.len() as u16).to_le_bytes());
        b.extend_from_slice(header.as_bytes());
        b.resize(b.len() + body, 0);
        b
    };
    let bomb = npz("bomb.npz", &[("posedirs.npy", npy("(13107200,)", 100 << 20))]);
    expect(
        &["model", "info", "--model", &bomb],
        "larger than the 64 MiB accepted",
    );
    let shape = npz("shape.npz", &[("v_template.npy", npy("(1000000, 1000000)", 64))]);
    expect(&["model", "info", "--model", &shape], "v_template");

    // A colour PNG whose header claims 100000 × 100000 pixels (30 GB decoded).
    let folder = fixture_copy(&dir);
    let png = folder.join("rgb/000000.png");
    let mut bytes = std::fs::read(&png).unwrap();
    bytes[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    bytes[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32fast::hash(&bytes[12..29]);
    bytes[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(&png, bytes).unwrap();
    let graph = source_graph(&dir, "folder", &folder, &["jsonl"]);
    // The folder source skips that frame with a warning naming the file and the limit.
    let out = dir.join("out");
    let o = sharpy_within_a_gibibyte(&["run", &graph, "--quiet", "--out", &out.to_string_lossy()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("rgb/000000.png") && t.contains("larger than the 512 MiB accepted"),
        "{t}"
    );

    // MCAPs that made the mcap crate's parser reserve gigabytes (both found by libFuzzer): a
    // header record claiming a 2.8 GB profile string, reserved before it was checked against the
    // record; and a chunk index whose map is not a whole number of entries, so the parser read
    // past the map and took a piece of the next field as a 2.3 GB string length.
    let mut bytes = std::fs::read("tests/fixtures/mcap/ros2_cdr.mcap").unwrap();
    // Magic (8 bytes), opcode (1), record length (u64), then the profile's u32 length.
    assert_eq!(bytes[8], 0x01, "the first record is the header");
    bytes[17..21].copy_from_slice(&2_812_782_503u32.to_le_bytes());
    let long_string = dir.join("long_string.mcap");
    std::fs::write(&long_string, bytes).unwrap();
    let partial_map =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcap/fuzz_chunk_index_map.mcap");
    let nested_chunk =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcap/fuzz_chunk_in_chunk.mcap");
    for (mcap, says) in [
        (long_string, ["long_string.mcap", "header record", "2812782503"]),
        (
            nested_chunk,
            ["fuzz_chunk_in_chunk.mcap", "chunk record", "a string claims"],
        ),
        (
            partial_map,
            [
                "fuzz_chunk_index_map.mcap",
                "chunk index record",
                "10-byte entries",
            ],
        ),
    ] {
        let graph = source_graph(&dir, "mcap_reader", &mcap, &["jsonl"]);
        let o = sharpy_within_a_gibibyte(&[
            "run",
            &graph,
            "--quiet",
            "--out",
            &dir.join("mcap_out").to_string_lossy(),
        ]);
        let t = text(&o);
        assert!(!o.status.success(), "{t}");
        assert!(says.iter().all(|s| t.contains(s)), "{t}");
        assert!(!t.contains("panicked") && !t.contains("memory allocation"), "{t}");
    }
}

#[test]
fn an_error_names_its_cause_once() {
    let o = sharpy(&["model", "info", "--model", "no/such/model.npz"]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("no/such/model.npz"), "{t}");
    assert_eq!(t.matches("No such file or directory").count(), 1, "{t}");
}

/// Writes `dir/SOURCE_KIND.ron`: a `source_kind` source reading `path` into each of the `sinks`
/// kinds (node ids = kind names); its path.
fn source_graph(dir: &Path, source_kind: &str, path: &Path, sinks: &[&str]) -> String {
    let graph = dir.join(format!("{source_kind}.ron"));
    let nodes: Vec<String> = sinks
        .iter()
        .map(|k| format!("(id: {k:?}, kind: {k:?})"))
        .collect();
    let edges: Vec<String> = sinks
        .iter()
        .map(|k| format!("(from: \"source.frame\", to: \"{k}.frame\")"))
        .collect();
    std::fs::write(
        &graph,
        format!(
            "(nodes: [(id: \"source\", kind: {source_kind:?}, params: {{\"path\": {:?}}}), {}], edges: [{}])",
            path.to_string_lossy(),
            nodes.join(", "),
            edges.join(", ")
        ),
    )
    .expect("writing the graph");
    graph.to_string_lossy().into_owned()
}

/// A graph: folder source → results.jsonl and recording.mcap.
fn folder_to_files_graph(dir: &Path, folder: &Path) -> String {
    source_graph(dir, "folder", folder, &["jsonl", "mcap_writer"])
}

/// The frames an MCAP file gives back, read by `sharpy` itself (mcap_reader → jsonl).
fn frames_in_mcap(dir: &Path, mcap: &Path) -> usize {
    let dir = dir.join("read_back");
    std::fs::create_dir_all(&dir).expect("creating the test folder");
    let graph = source_graph(&dir, "mcap_reader", mcap, &["jsonl"]);
    let out = dir.join("out");
    let o = sharpy(&["run", &graph, "--quiet", "--out", &out.to_string_lossy()]);
    assert!(o.status.success(), "the MCAP reads back: {}", text(&o));
    std::fs::read_to_string(out.join("results.jsonl"))
        .expect("reading the run's results")
        .lines()
        .count()
}

/// A copy of the 3-frame H2O fixture in `dir/h2o`.
fn fixture_copy(dir: &Path) -> PathBuf {
    let folder = dir.join("h2o");
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/h2o_tiny");
    for sub in ["", "rgb", "depth", "hand_pose"] {
        std::fs::create_dir_all(folder.join(sub)).expect("creating the test folder");
        for e in std::fs::read_dir(fixture.join(sub)).expect("listing the fixture") {
            let p = e.expect("listing the fixture").path();
            if p.is_file() {
                std::fs::copy(
                    &p,
                    folder.join(sub).join(p.file_name().expect("a fixture file name")),
                )
                .expect("copying the fixture");
            }
        }
    }
    folder
}

#[test]
fn a_node_failing_at_frame_k_leaves_frames_before_it_complete_in_every_sink() {
    let dir = tmp("fail_at_k");
    // A recording cut off in its third frame: the reader gives two frames, then fails.
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcap/ros2_cdr.mcap");
    let bytes = std::fs::read(fixture).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 7 / 10]).unwrap();
    let graph = source_graph(&dir, "mcap_reader", &cut, &["jsonl", "mcap_writer"]);
    let out = dir.join("out");
    let o = sharpy(&["run", &graph, "--quiet", "--out", &out.to_string_lossy()]);
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(
        t.contains("node \"source\" failed on frame 2") && t.contains("cut.mcap"),
        "{t}"
    );
    let rows = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert_eq!(rows.lines().count(), 2, "frames 0 and 1 complete");
    assert!(
        rows.lines()
            .all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok())
    );
    assert_eq!(
        frames_in_mcap(&dir, &out.join("recording.mcap")),
        2,
        "the MCAP is finalised"
    );
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["frames"], 2, "{stats}");
}

#[test]
fn a_bad_frame_of_a_folder_recording_is_skipped_with_a_counted_warning() {
    let dir = tmp("skip_frame");
    let folder = fixture_copy(&dir);
    // Frame 1: its depth image missing. Frame 2: its colour PNG cut in half.
    std::fs::remove_file(folder.join("depth/000001.png")).unwrap();
    let png = folder.join("rgb/000002.png");
    let bytes = std::fs::read(&png).unwrap();
    std::fs::write(&png, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.join("out");
    let o = sharpy(&[
        "run",
        &folder_to_files_graph(&dir, &folder),
        "--quiet",
        "--out",
        &out.to_string_lossy(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("2 frame(s) skipped") && t.contains("depth/000001.png") && t.contains("rgb/000002.png"),
        "{t}"
    );
    let rows = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert_eq!(rows.lines().count(), 1, "frame 0 only");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["nodes"][0]["warnings"], 2, "{stats}");
    // Colour and depth of different sizes: skipped the same way. Depth all zero: kept, warned.
    let folder = fixture_copy(&tmp("skip_frame_sizes"));
    std::fs::copy(folder.join("depth/000000.png"), folder.join("depth/000001.png")).unwrap();
    let small = sharpy_small_depth_png();
    std::fs::write(folder.join("depth/000002.png"), small).unwrap();
    let out = dir.join("out_sizes");
    let o = sharpy(&[
        "run",
        &folder_to_files_graph(&dir, &folder),
        "--quiet",
        "--out",
        &out.to_string_lossy(),
    ]);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("depth must be registered to colour"),
        "{t}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("results.jsonl"))
            .unwrap()
            .lines()
            .count(),
        2
    );
}

/// A valid 4 × 3 16-bit depth PNG of zeros (smaller than any fixture's colour image).
fn sharpy_small_depth_png() -> Vec<u8> {
    // Signature, IHDR (4 × 3, 16-bit grey), one IDAT (zlib stored block of 3 rows: filter byte + 8
    // zero bytes each), IEND.
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32fast::hash(&body).to_be_bytes());
    }
    let raw = vec![0u8; 3 * 9];
    let adler = {
        let (mut a, mut b) = (1u32, 0u32);
        for &x in &raw {
            a = (a + u32::from(x)) % 65521;
            b = (b + a) % 65521;
        }
        (b << 16) | a
    };
    let mut zlib = vec![0x78, 0x01, 0x01];
    zlib.extend_from_slice(&(raw.len() as u16).to_le_bytes());
    zlib.extend_from_slice(&(!(raw.len() as u16)).to_le_bytes());
    zlib.extend_from_slice(&raw);
    zlib.extend_from_slice(&adler.to_be_bytes());
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&4u32.to_be_bytes());
    ihdr.extend_from_slice(&3u32.to_be_bytes());
    ihdr.extend_from_slice(&[16, 0, 0, 0, 0]);
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(&mut png, b"IDAT", &zlib);
    chunk(&mut png, b"IEND", &[]);
    png
}

#[test]
fn a_full_disk_stops_the_run_naming_the_file_and_the_other_sinks_stay_valid() {
    if !Path::new("/dev/full").exists() {
        eprintln!("no /dev/full on this machine: nothing to test");
        return;
    }
    let dir = tmp("disk_full");
    let folder = fixture_copy(&dir);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink("/dev/full", out.join("results.jsonl")).unwrap();
    let o = sharpy(&[
        "run",
        &folder_to_files_graph(&dir, &folder),
        "--quiet",
        "--out",
        &out.to_string_lossy(),
    ]);
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(
        t.contains("results.jsonl") && t.contains("No space left on device"),
        "{t}"
    );
    assert!(!t.contains("panicked"), "{t}");
    // The recording the run made meanwhile is complete and readable, and so is stats.json.
    let frames = frames_in_mcap(&dir, &out.join("recording.mcap"));
    assert!(frames <= 3, "{frames}");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    assert!(stats["frames"].is_u64(), "{stats}");
}
