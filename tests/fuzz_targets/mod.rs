//! One function per parser of outside data, each taking arbitrary bytes and required never to
//! panic (an error is fine): the bodies of the cargo-fuzz targets in `fuzz/` and of the short
//! fixed-seed replay that every test run does (`tests/fuzz_replay.rs`).

#![allow(dead_code)]

mod structured;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A scratch file of this process for parsers that read a path.
fn scratch(name: &str, data: &[u8]) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("sharpy-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("scratch folder");
        d
    });
    let path = dir.join(name);
    std::fs::write(&path, data).expect("scratch file");
    path
}

/// A valid graph that `--set` overrides are checked against.
const GRAPH: &str = r#"(
    nodes: [
        (id: "source", kind: "synthetic", params: {"frames": 3, "width": 64, "height": 48}),
        (id: "oracle", kind: "oracle"),
        (id: "jsonl", kind: "jsonl"),
    ],
    edges: [
        (from: "source.frame", to: "oracle.frame"),
        (from: "source.frame", to: "jsonl.frame"),
    ],
)"#;

/// A RON graph file: parsed and checked against every node kind.
pub fn graph(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let file = Path::new("fuzz.ron");
    if let Ok(g) = sharpy_graph::parse_graph(&text, file) {
        let _ = sharpy_graph::check(&g, file, &sharpy_nodes::registry(), &[]);
    }
}

/// `--set` values, each line one NODE.PARAM=VALUE, checked against a valid graph.
pub fn set(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let overrides: Vec<sharpy_graph::Override> = text.lines().filter_map(|l| l.parse().ok()).collect();
    let file = Path::new("fuzz.ron");
    let g = sharpy_graph::parse_graph(GRAPH, file).expect("the fixed graph parses");
    let _ = sharpy_graph::check(&g, file, &sharpy_nodes::registry(), &overrides);
}

/// A `.npy` array.
pub fn npy(data: &[u8]) {
    let _ = sharpy_hand::npy::parse_npy(data);
}

/// A `.npz` hand model (zip archive of `.npy` arrays, then the model's own checks).
pub fn npz(data: &[u8]) {
    let _ = sharpy_hand::npz::load_npz_bytes(data, Path::new("fuzz.npz"), sharpy_hand::Side::Right);
}

/// A graph built from the registry's kinds, parameters and ports with fuzzed values and wiring
/// (structure-aware: [`structured::graph_file`]), and `--set` overrides, checked.
pub fn graph_structured(data: &[u8]) {
    static REGISTRY: OnceLock<sharpy_graph::Registry> = OnceLock::new();
    let registry = REGISTRY.get_or_init(sharpy_nodes::registry);
    let mut u = arbitrary::Unstructured::new(data);
    let Ok((text, overrides)) =
        structured::Gen::new(&mut u).and_then(|mut g| structured::graph_file(&mut g, registry))
    else {
        return;
    };
    let file = Path::new("fuzz.ron");
    if let Ok(g) = sharpy_graph::parse_graph(&text, file) {
        let _ = sharpy_graph::check(&g, file, registry, &overrides);
    }
}

/// An MCAP recording read to its end: records, chunks, Foxglove protobuf and JSON and ROS 2 CDR
/// camera messages.
pub fn mcap(data: &[u8]) {
    let path = scratch("fuzz.mcap", data);
    let Ok(mut r) = sharpy_io::McapFrameReader::open(&path, sharpy_io::McapReadOptions::default()) else {
        return;
    };
    for _ in 0..64 {
        match r.next_frame() {
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => break,
        }
    }
}

/// A RealSense bag read to its end: ROS 1 bag records and chunks (none, lz4, bz2), ROS 1 camera
/// messages, the extrinsics and the registration they describe.
pub fn realsense_bag(data: &[u8]) {
    let path = scratch("fuzz.bag", data);
    let opts = sharpy_io::RealSenseBagOptions {
        tolerance_ns: 20_000_000,
        depth_unit_m: None,
    };
    let Ok(mut r) = sharpy_io::RealSenseBagReader::open(&path, opts) else {
        return;
    };
    for _ in 0..64 {
        match r.next_frame() {
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => break,
        }
    }
}

/// A well-formed MCAP file of camera channels with fuzzed messages (structure-aware:
/// [`structured::mcap_file`]), read to its end.
pub fn mcap_structured(data: &[u8]) {
    let mut u = arbitrary::Unstructured::new(data);
    if let Ok(file) = structured::Gen::new(&mut u).and_then(|mut g| structured::mcap_file(&mut g)) {
        mcap(&file);
    }
}

/// A message that crossed a process or a machine (the zenoh bridge's wire encoding), decoded as
/// each message type.
pub fn wire(data: &[u8]) {
    use sharpy_messages::wire::decode;
    let _ = decode::<sharpy_messages::Frame>(data);
    let _ = decode::<sharpy_messages::Hands>(data);
    let _ = decode::<sharpy_messages::Labelled>(data);
    let _ = decode::<sharpy_messages::Matches>(data);
    let _ = decode::<sharpy_messages::HandStates>(data);
    let _ = decode::<sharpy_messages::Uncertainties>(data);
}

/// One camera message in each wire format the reader knows (ROS 2 CDR, Foxglove protobuf and
/// JSON), as an image and as a calibration, and its conversion to sharpy's images.
pub fn camera_message(data: &[u8]) {
    use sharpy_io::camera_msgs::{Wire, decode_calibration, decode_image, to_color, to_depth_mm};
    for wire in [Wire::Ros2Cdr, Wire::FoxgloveProto, Wire::FoxgloveJson] {
        if let Ok(m) = decode_image(wire, data) {
            let _ = to_color(&m);
            let _ = to_depth_mm(&m);
        }
        if let Ok(c) = decode_calibration(wire, data) {
            let _ = c.intrinsics();
        }
    }
}

/// The recording folder's text files: `cam_intrinsics.txt`, a `hand_pose/NNNNNN.txt` and
/// `calibration.json`.
pub fn h2o_text(data: &[u8]) {
    let path = scratch("fuzz.txt", data);
    let _ = sharpy_io::folder::read_intrinsics(&path);
    let _ = sharpy_io::folder::read_h2o_hand_pose(&path);
    // A folder's calibration.json, and the registration it sizes (capped at 8192 a side).
    if let Ok(rig) = sharpy_io::read_calibration(&path) {
        let _ = sharpy_io::DepthRegistration::new(&rig);
    }
}

/// A PNG read as a recording's colour image and as its depth image, and the same bytes as a JPEG
/// colour image.
pub fn png(data: &[u8]) {
    let path = scratch("fuzz.png", data);
    let _ = sharpy_io::png::read_color_png(&path);
    let _ = sharpy_io::png::read_depth_png(&path);
    // The same bytes as a JPEG colour image (a folder's color/ pattern may name .jpeg files).
    let path = scratch("fuzz.jpeg", data);
    let _ = sharpy_io::png::read_color_image(&path);
}

/// A results file read back (`sharpy eval`'s input).
pub fn jsonl(data: &[u8]) {
    let path = scratch("fuzz.jsonl", data);
    let _ = sharpy_io::read_rows(&path);
}

/// The pose prior and a pose corpus (`sharpy model prior`).
pub fn prior(data: &[u8]) {
    let path = scratch("fuzz.json", data);
    let _ = sharpy_hand::prior::PosePrior::load(&path);
    let _ = sharpy_hand::prior::PosePrior::load_corpus(&path);
}

/// An ONNX detector model loaded at a small input size.
#[cfg(feature = "network")]
pub fn onnx(data: &[u8]) {
    let path = scratch("fuzz.onnx", data);
    let _ = sharpy_detection::network::model::NetworkModel::load(&path, 32, 24);
}

/// A target: its name, its body and the committed files that seed it.
pub type Target = (&'static str, fn(&[u8]), &'static [&'static str]);

/// Every target.
pub const TARGETS: &[Target] = &[
    (
        "graph",
        graph,
        &[
            "examples/track_learned.ron",
            "examples/track_synthetic.ron",
            "examples/ball_rotation.ron",
        ],
    ),
    ("graph_structured", graph_structured, &[]),
    ("set", set, &[]),
    ("npy", npy, &[]),
    ("npz", npz, &[]),
    (
        "mcap",
        mcap,
        &[
            "tests/fixtures/mcap/ros2_cdr.mcap",
            "tests/fixtures/mcap/foxglove_protobuf.mcap",
            "tests/fixtures/mcap/ros2_unaligned_tiny.mcap",
        ],
    ),
    ("mcap_structured", mcap_structured, &[]),
    (
        "realsense_bag",
        realsense_bag,
        &[
            "tests/fixtures/realsense/tiny_none.bag",
            "tests/fixtures/realsense/tiny_lz4.bag",
            "tests/fixtures/realsense/tiny_bz2.bag",
        ],
    ),
    ("wire", wire, &[]),
    ("camera_message", camera_message, &[]),
    (
        "h2o_text",
        h2o_text,
        &[
            "tests/fixtures/h2o_tiny/cam_intrinsics.txt",
            "tests/fixtures/h2o_tiny/hand_pose/000000.txt",
        ],
    ),
    (
        "png",
        png,
        &[
            "tests/fixtures/h2o_tiny/rgb/000000.png",
            "tests/fixtures/h2o_tiny/depth/000000.png",
        ],
    ),
    ("jsonl", jsonl, &[]),
    ("prior", prior, &[]),
    #[cfg(feature = "network")]
    (
        "onnx",
        onnx,
        &[
            "detection/tests/fixtures/detector_dense.onnx",
            "detection/tests/fixtures/detector_yolact.onnx",
        ],
    ),
];
