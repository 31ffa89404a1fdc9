//! A RealSense bag written by a tool no one here wrote (the Python `rosbags` package, through
//! tools/make_realsense_bag.py) from synthetic frames filmed by two cameras: the source reads it,
//! registers the depth camera's images onto the colour grid, and tracking matches the run on the
//! same frames as the renderer registered them (the colour camera's own depth).

mod common;

use common::sharpy_ok;
use sharpy_geometry::Image;
use sharpy_io::{RealSenseBagOptions, RealSenseBagReader};
use std::path::{Path, PathBuf};

const FIXTURES: &str = "tests/fixtures/realsense";
/// The frames of the fixture bags: `sharpy synth export` with these arguments.
const EXPORT: [&str; 8] = [
    "--sequence",
    "tour",
    "--frames",
    "6",
    "--no-noise",
    "--depth-camera",
    "tests/fixtures/realsense/depth_camera.json",
    "--out",
];
/// Median keypoint difference allowed between the two runs, m (the runs need the learned
/// detector).
#[cfg(feature = "network")]
const MAX_MEDIAN_DIFFERENCE: f64 = 0.015;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The synthetic frames behind the fixtures, exported again into `name`.
fn export(name: &str) -> PathBuf {
    export_with(name, &EXPORT)
}

/// The 32×24 frames behind the tiny fixtures (the fuzz seeds and the ROS 2 bag).
const TINY: [&str; 12] = [
    "--sequence",
    "tour",
    "--frames",
    "2",
    "--width",
    "32",
    "--height",
    "24",
    "--no-noise",
    "--depth-camera",
    "tests/fixtures/realsense/depth_camera_tiny.json",
    "--out",
];

fn export_with(name: &str, export_args: &[&str]) -> PathBuf {
    let dir = scratch(name);
    let mut args = vec!["synth", "export"];
    args.extend(export_args);
    let out = dir.to_string_lossy().into_owned();
    args.push(&out);
    sharpy_ok(&args);
    // The renderer's own registration: the colour camera's depth, read as a folder.
    let k = &serde_json::from_str::<serde_json::Value>(
        &std::fs::read_to_string(dir.join("depth_camera.json")).expect("depth_camera.json"),
    )
    .expect("JSON")["color"];
    let f = |n: &str| k[n].as_f64().expect("a number");
    std::fs::write(
        dir.join("cam_intrinsics.txt"),
        format!(
            "{} {} {} {} {} {}",
            f("fx"),
            f("fy"),
            f("cx"),
            f("cy"),
            f("width"),
            f("height")
        ),
    )
    .expect("cam_intrinsics.txt");
    dir
}

fn frames(bag: &Path) -> Vec<sharpy_messages::Frame> {
    let opts = RealSenseBagOptions {
        tolerance_ns: 20_000_000,
        depth_unit_m: None,
    };
    let mut r = RealSenseBagReader::open(bag, opts).expect("opens");
    let mut out = Vec::new();
    while let Some(f) = r
        .next_frame()
        .unwrap_or_else(|e| panic!("{}: {e}", bag.display()))
    {
        out.push(f);
    }
    out
}

fn png_color(path: &Path) -> Image<[u8; 3]> {
    sharpy_io::png::read_color_png(path).expect("colour PNG")
}

fn png_depth(path: &Path) -> Image<u16> {
    sharpy_io::png::read_depth_png(path).expect("depth PNG")
}

/// The median |registered − truth| over the pixels where both have depth, mm, and their count.
fn median_error(registered: &Image<u16>, truth: &Image<u16>) -> (u16, usize) {
    let mut errors: Vec<u16> = registered
        .data()
        .iter()
        .zip(truth.data())
        .filter(|&(&r, &t)| r > 0 && t > 0)
        .map(|(&r, &t)| r.abs_diff(t))
        .collect();
    errors.sort_unstable();
    (
        errors.get(errors.len() / 2).copied().unwrap_or(u16::MAX),
        errors.len(),
    )
}

#[test]
fn a_rosbags_written_realsense_bag_is_registered_like_the_renderer_does() {
    let export = export("realsense_export_registered");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for tiny in ["tiny_none.bag", "tiny_lz4.bag", "tiny_bz2.bag"] {
        let frames = frames(&root.join(FIXTURES).join(tiny));
        assert_eq!(frames.len(), 2, "{tiny}: the fuzz seeds are whole recordings");
        assert_eq!(
            (frames[1].color.size(), frames[1].depth.size()),
            ((32, 24), (32, 24))
        );
    }
    for (bag, n) in [("tour_bz2.bag", 6), ("first_frame_lz4.bag", 1)] {
        let frames = frames(&root.join(FIXTURES).join(bag));
        assert_eq!(frames.len(), n, "{bag}");
        for f in &frames {
            let name = format!("{:06}.png", f.index);
            // The fixture holds these very frames (else: regenerate it, see its README).
            assert!(
                f.color == png_color(&export.join("color").join(&name)),
                "{bag}: frame {} is not the export's colour image",
                f.index
            );
            let truth = png_depth(&export.join("depth").join(&name));
            let (median, compared) = median_error(&f.depth, &truth);
            assert!(compared > 200_000, "{bag}: {compared} pixels compared");
            assert!(median <= 1, "{bag}: median {median} mm");
        }
    }
}

#[test]
#[cfg(feature = "network")]
fn tracking_a_realsense_bag_matches_tracking_the_renderers_registration() {
    let export = export("realsense_export_tracked");
    let (from_bag, from_folder) = (scratch("realsense_bag_run"), scratch("realsense_folder_run"));
    let bag = format!("source.path={FIXTURES}/tour_bz2.bag");
    sharpy_ok(&[
        "run",
        "examples/track_realsense.ron",
        "--quiet",
        "--out",
        &from_bag.to_string_lossy(),
        "--set",
        &bag,
    ]);
    let folder = format!("source.path={}", export.display());
    sharpy_ok(&[
        "run",
        "examples/track_folder.ron",
        "--quiet",
        "--out",
        &from_folder.to_string_lossy(),
        "--set",
        &folder,
        "--set",
        "source.color=color/{n:06}.png",
        "--set",
        "source.depth=depth/{n:06}.png",
    ]);
    // The outputs of track_folder.ron, by the same names.
    for file in ["results.jsonl", "quality.json", "recording.mcap", "stats.json"] {
        assert!(from_bag.join(file).is_file(), "track_realsense wrote no {file}");
        assert!(from_folder.join(file).is_file(), "track_folder wrote no {file}");
    }
    let rows = |dir: &Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(dir.join("results.jsonl"))
            .expect("results.jsonl")
            .lines()
            .map(|l| serde_json::from_str(l).expect("a JSON row"))
            .collect()
    };
    let (a, b) = (rows(&from_bag), rows(&from_folder));
    assert_eq!(a.len(), 6);
    assert_eq!(b.len(), 6);
    let mut differences = Vec::new();
    for (ra, rb) in a.iter().zip(&b) {
        let (ha, hb) = (
            ra["hands"].as_array().expect("hands"),
            rb["hands"].as_array().expect("hands"),
        );
        assert_eq!(ha.len(), 1, "frame {}: one hand from the bag", ra["frame"]);
        assert_eq!(hb.len(), 1, "frame {}: one hand from the folder", rb["frame"]);
        assert_eq!(ha[0]["side"], hb[0]["side"]);
        let points = |h: &serde_json::Value| -> Vec<[f64; 3]> {
            h["keypoints"]
                .as_array()
                .expect("keypoints")
                .iter()
                .map(|p| std::array::from_fn(|i| p[i].as_f64().expect("a coordinate")))
                .collect()
        };
        for (p, q) in points(&ha[0]).iter().zip(points(&hb[0])) {
            differences.push((0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt());
        }
    }
    differences.sort_by(f64::total_cmp);
    let median = differences[differences.len() / 2];
    assert_eq!(differences.len(), 6 * 21);
    assert!(
        median <= MAX_MEDIAN_DIFFERENCE,
        "median keypoint difference {:.1} mm",
        median * 1e3
    );
}

const ROS2_UNALIGNED: &str = "tests/fixtures/mcap/ros2_unaligned_tiny.mcap";

fn read_mcap(path: &Path) -> (Vec<sharpy_messages::Frame>, Option<sharpy_io::IoError>) {
    let opts = sharpy_io::McapReadOptions {
        tolerance_ns: 20_000_000,
        ..Default::default()
    };
    let mut r = sharpy_io::McapFrameReader::open(path, opts).expect("opens");
    let mut frames = Vec::new();
    loop {
        match r.next_frame() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => return (frames, None),
            Err(e) => return (frames, Some(e)),
        }
    }
}

#[test]
fn a_ros2_bag_without_aligned_depth_is_registered_with_its_own_camera_info_and_tf_static() {
    let export = export_with("ros2_export", &TINY);
    let (frames, err) = read_mcap(&Path::new(env!("CARGO_MANIFEST_DIR")).join(ROS2_UNALIGNED));
    assert!(err.is_none(), "{err:?}");
    assert_eq!(frames.len(), 2);
    for f in &frames {
        let name = format!("{:06}.png", f.index);
        // The colour camera's calibration, though the depth camera's comes first in the file.
        assert_eq!((f.intrinsics.width, f.intrinsics.fx), (32, 30.0));
        assert!(f.color == png_color(&export.join("color").join(&name)));
        let (median, compared) = median_error(&f.depth, &png_depth(&export.join("depth").join(&name)));
        assert!(compared > 500, "{compared} pixels compared");
        assert!(median <= 1, "frame {}: median {median} mm", f.index);
    }
}

#[test]
fn an_unaligned_ros2_bag_without_tf_static_says_what_is_missing() {
    // The fixture again, without its /tf_static channel.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(root.join(ROS2_UNALIGNED)).expect("fixture");
    let path = scratch("no_tf_static.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&path).expect("create"),
    ))
    .expect("writer");
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        if m.channel.topic != "/tf_static" {
            w.write(&m).expect("write");
        }
    }
    w.finish().expect("finish");
    drop(w);
    let (frames, err) = read_mcap(&path);
    assert!(frames.is_empty());
    let e = err.expect("refused").to_string();
    assert!(
        e.contains(
            "/camera/camera/depth/image_rect_raw (frame camera_depth_optical_frame) is not registered"
        ) && e.contains("no /tf_static transforms")
            && e.contains("source.calibration"),
        "{e}"
    );
}

#[test]
fn depth_that_starts_late_is_still_registered_with_its_own_camera() {
    // The fixture's first frame, its colour twelve times before any depth message (a depth stream
    // that starts late): the reader waits for the depth camera's description instead of taking
    // the depth as registered.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(root.join(ROS2_UNALIGNED)).expect("fixture");
    let messages: Vec<mcap::Message<'_>> = mcap::MessageStream::new(&bytes)
        .expect("an MCAP file")
        .map(|m| m.expect("a message"))
        .collect();
    let first = |topic: &str| {
        messages
            .iter()
            .find(|m| m.channel.topic == topic)
            .unwrap_or_else(|| panic!("no {topic}"))
            .clone()
    };
    let path = scratch("late_depth.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&path).expect("create"),
    ))
    .expect("writer");
    w.write(&first("/tf_static")).expect("write");
    w.write(&first("/camera/camera/color/camera_info"))
        .expect("write");
    for _ in 0..12 {
        w.write(&first("/camera/camera/color/image_raw")).expect("write");
    }
    w.write(&first("/camera/camera/depth/camera_info"))
        .expect("write");
    for _ in 0..12 {
        w.write(&first("/camera/camera/depth/image_rect_raw"))
            .expect("write");
    }
    w.finish().expect("finish");
    drop(w);
    let (frames, err) = read_mcap(&path);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(frames.len(), 12);
    assert!(
        frames
            .iter()
            .all(|f| f.depth.size() == (32, 24) && f.depth.data().iter().any(|&d| d > 0))
    );
}
