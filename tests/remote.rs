//! One graph across two processes over zenoh on 127.0.0.1: the camera side
//! (examples/remote_camera.ron) and the tracker side (examples/remote_tracker.ron) give the
//! results.jsonl of the single-process learned pipeline byte for byte; a camera killed mid-run
//! leaves the tracker to end cleanly, its files complete, saying why it ended.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("remote").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("creating the test folder");
    dir
}

fn sharpy(args: &[String]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sharpy"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A TCP port that was free a moment ago on 127.0.0.1.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Starts the tracker side listening on `port`, writing to `out`.
fn tracker(port: u16, out: &Path, extra: &[&str]) -> Child {
    let mut a = args(&["run", "examples/remote_tracker.ron", "--quiet", "--out"]);
    a.push(out.to_string_lossy().into_owned());
    a.extend(args(&[
        "--set",
        &format!("subscribe.listen=tcp/127.0.0.1:{port}"),
    ]));
    for e in extra {
        a.extend(args(&["--set", e]));
    }
    sharpy(&a)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tracker starts")
}

/// The camera side connecting to `port`, over `frames` frames.
fn camera(port: u16, out: &Path, frames: u32) -> Command {
    let mut a = args(&["run", "examples/remote_camera.ron", "--quiet", "--out"]);
    a.push(out.to_string_lossy().into_owned());
    a.extend(args(&[
        "--set",
        &format!("publish.connect=tcp/127.0.0.1:{port}"),
        "--set",
        &format!("source.frames={frames}"),
    ]));
    sharpy(&a)
}

#[test]
fn the_learned_pipeline_split_over_zenoh_gives_the_single_process_results() {
    let dir = tmp("split");
    let port = free_port();
    let t = tracker(port, &dir.join("tracker"), &[]);
    let cam = camera(port, &dir.join("camera"), 30)
        .output()
        .expect("camera runs");
    assert!(cam.status.success(), "camera: {}", text(&cam));
    let tr = t.wait_with_output().expect("tracker ends");
    assert!(tr.status.success(), "tracker: {}", text(&tr));
    assert!(text(&tr).contains("received 30 frames"), "{}", text(&tr));

    let single = dir.join("single");
    let mut a = args(&[
        "run",
        "examples/track_learned.ron",
        "--quiet",
        "--set",
        "source.frames=30",
        "--out",
    ]);
    a.push(single.to_string_lossy().into_owned());
    let o = sharpy(&a).output().expect("single run");
    assert!(o.status.success(), "{}", text(&o));
    let (split, one) = (
        std::fs::read(dir.join("tracker/results.jsonl")).expect("split results"),
        std::fs::read(single.join("results.jsonl")).expect("single results"),
    );
    assert_eq!(split.len(), one.len());
    assert!(
        split == one,
        "results.jsonl differs between the split and the single-process run"
    );
}

#[test]
fn a_camera_killed_mid_run_leaves_the_tracker_to_end_cleanly() {
    let dir = tmp("killed");
    let port = free_port();
    let t = tracker(port, &dir.join("tracker"), &["subscribe.timeout_s=2"]);
    let mut cam = camera(port, &dir.join("camera"), 100_000)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("camera starts");
    // Let some frames through, then kill the camera without a chance to say goodbye.
    let jsonl = dir.join("tracker/results.jsonl");
    let start = Instant::now();
    while std::fs::read_to_string(&jsonl).map_or(0, |s| s.lines().count()) < 10 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no results after two minutes"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    cam.kill().expect("kill");
    let _ = cam.wait();
    let tr = t.wait_with_output().expect("tracker ends");
    let msg = text(&tr);
    assert!(tr.status.success(), "{msg}");
    assert!(
        msg.contains("stream ended early: the publisher went silent after frame"),
        "{msg}"
    );
    // Every line written is a whole result, and the metrics were finalised.
    let lines = std::fs::read_to_string(&jsonl).expect("results");
    assert!(lines.ends_with('\n'));
    let n = lines.lines().count();
    assert!(n >= 10, "{n} lines");
    for (i, l) in lines.lines().enumerate() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("line {i}: {e}"));
        assert_eq!(v["frame"].as_u64(), Some(i as u64), "line {i}");
    }
    assert!(dir.join("tracker/metrics.json").exists());
    assert!(dir.join("tracker/stats.json").exists());
}
