//! The `ros2_subscribe` source against a stand-in for a ROS 2 camera driver on rmw_zenoh: a
//! publisher in the test writes the keys rmw_zenoh uses (`DOMAIN/TOPIC/DDS_TYPE/RIHS01_…`) and
//! the CDR bytes of sensor_msgs Image and CameraInfo, on 127.0.0.1 only.

use sharpy_io::ros2_msgs;
use sharpy_messages::{Frame, Intrinsics};
use sharpy_nodes::bridge::ros2::{CAMERA_INFO_TYPE, IMAGE_TYPE, Ros2Source, kind};
use sharpy_runtime::{Flow, FrameContext, Inputs, Node, Outputs, ParamValue};

mod bridge_common;
use bridge_common::{free_port, text};

fn ctx() -> sharpy_runtime::BuildContext {
    bridge_common::ctx("camera")
}

fn params(given: &[(&str, ParamValue)]) -> Result<sharpy_runtime::Params, String> {
    bridge_common::params(&kind(), given)
}
use std::collections::BTreeMap;
use zenoh::Wait;

/// A type hash as rmw_zenoh writes it (the node matches any).
const HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
const COLOR: &str = "/cam/color/image_raw";
const DEPTH: &str = "/cam/aligned_depth_to_color/image_raw";
const INFO: &str = "/cam/color/camera_info";
const W: u32 = 8;
const H: u32 = 6;

fn source(port: u16, extra: &[(&str, ParamValue)]) -> Ros2Source {
    let mut given = vec![
        ("domain_id", ParamValue::Int(3)),
        ("color_topic", text(COLOR)),
        ("depth_topic", text(DEPTH)),
        ("info_topic", text(INFO)),
        ("listen", text(&format!("tcp/127.0.0.1:{port}"))),
        ("timeout_s", ParamValue::Float(1.0)),
        ("start_timeout_s", ParamValue::Float(20.0)),
    ];
    given.extend(extra.iter().cloned());
    Ros2Source::build(&ctx(), &params(&given).expect("params")).expect("source")
}

fn intrinsics() -> Intrinsics {
    Intrinsics::new(10.0, 11.0, 3.5, 2.5, W, H).expect("intrinsics")
}

/// Frame `k`'s messages: (topic, type, CDR bytes). Depth is stamped 2 ms after colour, as a
/// driver's aligned depth may be.
fn messages(k: u64) -> Vec<(&'static str, &'static str, Vec<u8>)> {
    let t = 1_700_000_000_000_000_000 + k * 33_000_000;
    let color = ros2_msgs::image(t, "cam", (W, H), "rgb8", 3 * W, |b| {
        for (i, p) in b.chunks_mut(3).enumerate() {
            p.copy_from_slice(&[k as u8, i as u8, 7]);
        }
    });
    let depth = ros2_msgs::image(t + 2_000_000, "cam", (W, H), "16UC1", 2 * W, |b| {
        for p in b.chunks_mut(2) {
            p.copy_from_slice(&(500 + k as u16).to_le_bytes());
        }
    });
    vec![
        (
            INFO,
            CAMERA_INFO_TYPE,
            ros2_msgs::camera_info(t, "cam", &intrinsics()),
        ),
        (COLOR, IMAGE_TYPE, color),
        (DEPTH, IMAGE_TYPE, depth),
    ]
}

/// A stand-in camera driver: connects to `port`, waits for the subscriber, sends `payloads`
/// ((topic, type, bytes) in order) on rmw_zenoh's keys for domain 3, then goes silent.
fn camera(port: u16, payloads: Vec<(&'static str, &'static str, Vec<u8>)>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let session = bridge_common::peer_session(port);
        let mut publishers = BTreeMap::new();
        for topic in [INFO, COLOR, DEPTH, "/cam/other"] {
            let ty = if topic == INFO {
                CAMERA_INFO_TYPE
            } else {
                IMAGE_TYPE
            };
            let key = format!("3/{}/{ty}/{HASH}", topic.trim_start_matches('/'));
            let p = session
                .declare_publisher(key)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .expect("publisher");
            publishers.insert(topic, p);
        }
        for topic in [INFO, COLOR, DEPTH] {
            while !publishers[topic]
                .matching_status()
                .wait()
                .is_ok_and(|m| m.matching())
            {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        }
        for (topic, _, bytes) in payloads {
            publishers[topic].put(bytes).wait().expect("put");
            // A camera's pace: the node's queue never fills.
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        drop(publishers);
        session.close().wait().expect("close");
    })
}

fn drain(src: &mut Ros2Source) -> Result<Vec<Frame>, String> {
    let specs = kind().outputs;
    let mut got = Vec::new();
    for k in 0.. {
        let mut out = Outputs::for_specs(&specs);
        let flow = src
            .process(
                &FrameContext::new(k, "camera"),
                &Inputs::from_parts(&[], vec![]),
                &mut out,
            )
            .map_err(|e| e.to_string())?;
        if flow == Flow::EndOfStream {
            return Ok(got);
        }
        got.push(out.get::<Frame>("frame").expect("a frame").clone());
    }
    unreachable!()
}

#[test]
fn a_ros2_camera_on_rmw_zenoh_keys_becomes_paired_frames() {
    let port = free_port();
    let mut src = source(port, &[]);
    src.start().expect("start");
    let mut sent: Vec<_> = (0..5).flat_map(messages).collect();
    // A stray image on another topic of the same type is not ours.
    sent.insert(4, ("/cam/other", IMAGE_TYPE, messages(9).remove(1).2));
    let cam = camera(port, sent);
    let frames = drain(&mut src).expect("frames");
    cam.join().expect("camera thread");
    src.finish().expect("finish");
    assert_eq!(frames.len(), 5);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.index, k as u64);
        assert_eq!(f.timestamp_ns, 1_700_000_000_000_000_000 + k as u64 * 33_000_000);
        assert_eq!(f.intrinsics, intrinsics());
        assert_eq!(f.color.get(3, 0), Some(&[k as u8, 3, 7]), "frame {k}");
        assert_eq!(f.depth.get(7, 5), Some(&(500 + k as u16)), "frame {k}");
    }
    let summary = src.summary().expect("summary");
    assert!(
        summary.contains("delivered 5 frames") && summary.contains("the camera went silent"),
        "{summary}"
    );
    assert_eq!(src.warnings(), 0, "{summary}");
}

#[test]
fn frames_ends_the_stream_after_that_many_and_unpaired_colour_is_counted() {
    let port = free_port();
    let mut src = source(
        port,
        &[
            ("frames", ParamValue::Int(3)),
            ("tolerance", ParamValue::Float(1.0)),
        ],
    );
    src.start().expect("start");
    // With a 1 ms tolerance the 2 ms depth offset pairs nothing but the frames whose depth is
    // restamped to match.
    let mut sent = Vec::new();
    for k in 0..6 {
        let mut m = messages(k);
        if k != 1 {
            let t = 1_700_000_000_000_000_000 + k * 33_000_000;
            m[2].2 = ros2_msgs::image(t, "cam", (W, H), "16UC1", 2 * W, |b| b.fill(1));
        }
        sent.extend(m);
    }
    let cam = camera(port, sent);
    let frames = drain(&mut src).expect("frames");
    cam.join().expect("camera thread");
    src.finish().expect("finish");
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[1].timestamp_ns, 1_700_000_000_000_000_000 + 2 * 33_000_000);
    assert_eq!(src.warnings(), 1, "{:?}", src.summary());
}

#[test]
fn a_message_that_is_not_cdr_is_an_error_naming_its_topic() {
    let port = free_port();
    let mut src = source(port, &[]);
    src.start().expect("start");
    let cam = camera(port, vec![(COLOR, IMAGE_TYPE, b"not a CDR message".to_vec())]);
    let err = drain(&mut src).expect_err("an error");
    cam.join().expect("camera thread");
    src.finish().expect("finish");
    assert!(err.contains(COLOR) && err.contains("CDR"), "{err}");
}

#[test]
fn topic_names_are_checked_before_anything_runs() {
    for (param, value, says) in [
        ("color_topic", "camera/color", "not a ROS 2 topic name"),
        ("depth_topic", "/a//b", "not a ROS 2 topic name"),
        ("info_topic", "/cam/*", "not a ROS 2 topic name"),
        ("depth_topic", COLOR, "also the colour topic"),
    ] {
        let p = params(&[
            ("color_topic", text(COLOR)),
            (param, text(value)),
            ("connect", text("tcp/127.0.0.1:7447")),
        ])
        .expect("params");
        let err = Ros2Source::build(&ctx(), &p)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains(param) && err.contains(says),
            "{param} = {value:?}: {err}"
        );
    }
}
