//! The MCAP reader on files written by a different implementation (tools/make_mcap_fixture.py,
//! Python `mcap`): foxglove protobuf and ROS 2 CDR, zstd and lz4 chunks; and damaged files, which
//! must give the frames before the damage and then an error naming the file.

mod common;

use common::*;
use sharpy_io::{IoError, McapFrameReader, McapReadOptions};
use sharpy_messages::Frame;
use std::path::Path;

fn opts() -> McapReadOptions {
    McapReadOptions {
        tolerance_ns: 20_000_000,
        ..McapReadOptions::default()
    }
}

fn read_all(path: &Path, opts: McapReadOptions) -> (Vec<Frame>, Option<IoError>) {
    let mut r = McapFrameReader::open(path, opts).expect("open");
    let mut frames = Vec::new();
    loop {
        match r.next_frame() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => return (frames, None),
            Err(e) => return (frames, Some(e)),
        }
    }
}

fn check_frames(frames: &[Frame]) {
    assert_eq!(frames.len() as u64, FRAMES);
    for (i, f) in frames.iter().enumerate() {
        let i = i as u64;
        assert_eq!(f.index, i);
        assert_eq!(f.timestamp_ns, i * PERIOD_NS, "colour time is the frame time");
        assert_eq!(f.intrinsics, intrinsics());
        assert_eq!(f.color, color(i), "colour of frame {i}");
        assert_eq!(f.depth, depth(i), "depth of frame {i}");
        assert!(f.ground_truth.is_none());
    }
}

#[test]
fn reads_foxglove_protobuf_from_python() {
    let (frames, err) = read_all(&fixtures().join("mcap/foxglove_protobuf.mcap"), opts());
    assert!(err.is_none(), "{err:?}");
    check_frames(&frames);
}

#[test]
fn reads_ros2_cdr_from_python() {
    // bgr8 colour, 32FC1 depth in metres, CameraInfo after the first images, a String channel.
    let (frames, err) = read_all(&fixtures().join("mcap/ros2_cdr.mcap"), opts());
    assert!(err.is_none(), "{err:?}");
    check_frames(&frames);
}

#[test]
fn explicit_topics_and_tolerance() {
    let path = fixtures().join("mcap/ros2_cdr.mcap");
    let explicit = McapReadOptions {
        color_topic: Some("/camera/image_raw".into()),
        depth_topic: Some("/camera/depth/image_raw".into()),
        calibration_topic: Some("/camera/camera_info".into()),
        ..opts()
    };
    let (frames, err) = read_all(&path, explicit);
    assert!(err.is_none(), "{err:?}");
    check_frames(&frames);
    // Depth comes 5 ms after colour: a 1 ms tolerance pairs nothing.
    let tight = McapReadOptions {
        tolerance_ns: 1_000_000,
        ..opts()
    };
    let mut r = McapFrameReader::open(&path, tight).expect("open");
    assert!(r.next_frame().expect("no error").is_none());
    assert_eq!(r.skipped(), FRAMES);
    let wrong = McapReadOptions {
        depth_topic: Some("/no/such/topic".into()),
        ..opts()
    };
    let (frames, err) = read_all(&path, wrong);
    assert!(frames.is_empty());
    let msg = err.expect("missing topic").to_string();
    assert!(
        msg.contains("ros2_cdr.mcap") && msg.contains("/no/such/topic") && msg.contains("/camera/image_raw"),
        "{msg}"
    );
}

#[test]
fn truncated_file_gives_the_frames_before_the_cut_then_an_error() {
    let src = fixtures().join("mcap/foxglove_protobuf.mcap");
    let bytes = std::fs::read(&src).expect("read");
    let dir = scratch("truncated");
    let path = dir.join("cut.mcap");
    // The fixture has ~4 KiB chunks: cutting at 70% keeps the first frames' chunks whole.
    std::fs::write(&path, &bytes[..bytes.len() * 7 / 10]).expect("write");
    let (frames, err) = read_all(&path, opts());
    assert!(
        !frames.is_empty() && (frames.len() as u64) < FRAMES,
        "{} frames",
        frames.len()
    );
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.color, color(i as u64));
    }
    let msg = err.expect("truncation is an error").to_string();
    assert!(msg.contains("cut.mcap") && msg.contains("truncated"), "{msg}");
    assert!(msg.contains(&format!("after {} frame", frames.len())), "{msg}");
}

#[test]
fn corrupt_inputs_error_cleanly() {
    let dir = scratch("corrupt");
    let src = std::fs::read(fixtures().join("mcap/ros2_cdr.mcap")).expect("read");
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty.mcap", Vec::new()),
        ("garbage.mcap", b"this is not an mcap file at all".to_vec()),
        ("magic_only.mcap", src[..8].to_vec()),
        ("flipped.mcap", {
            // Damage a chunk in the middle: its CRC or decompression fails.
            let mut b = src.clone();
            let mid = b.len() / 2;
            for x in &mut b[mid..mid + 64] {
                *x ^= 0x5a;
            }
            b
        }),
    ];
    for (name, bytes) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("write");
        let (_, err) = read_all(&path, opts());
        let msg = err.unwrap_or_else(|| panic!("{name} must fail")).to_string();
        assert!(msg.contains(name), "{name}: {msg}");
    }
    assert!(McapFrameReader::open(dir.join("absent.mcap"), opts()).is_err());
}

/// The error that reading the first frame of a committed fixture gives.
fn first_frame_error(name: &str) -> String {
    let path = fixtures().join("mcap").join(name);
    let mut r = McapFrameReader::open(&path, McapReadOptions::default()).expect("open");
    r.next_frame().expect_err("refused").to_string()
}

#[test]
fn an_attachment_too_short_for_its_crc_is_an_error_not_a_panic() {
    // Found by libFuzzer: the mcap crate's parser slices the CRC off the record's end before
    // checking that the record holds one.
    let err = first_frame_error("fuzz_attachment_cut.mcap");
    assert!(
        err.contains("fuzz_attachment_cut.mcap") && err.contains("attachment record"),
        "{err}"
    );
}

#[test]
fn a_chunk_index_map_of_partial_entries_is_an_error_not_an_allocation() {
    // Found by libFuzzer: a chunk index whose map length is not a whole number of entries makes
    // the mcap crate's parser read past the map, take a piece of the next field as the compression
    // string's length (2.3 GB) and reserve it.
    let err = first_frame_error("fuzz_chunk_index_map.mcap");
    assert!(
        err.contains("fuzz_chunk_index_map.mcap") && err.contains("chunk index record"),
        "{err}"
    );
}

#[test]
fn a_chunk_inside_a_chunk_is_an_error_not_an_allocation() {
    // Found by libFuzzer: a chunk record inside a chunk reaches the mcap crate's record parser,
    // which reserved the 3.4 GB that the damaged compression string's length claimed.
    let err = first_frame_error("fuzz_chunk_in_chunk.mcap");
    assert!(
        err.contains("fuzz_chunk_in_chunk.mcap")
            && err.contains("chunk record")
            && err.contains("a string claims"),
        "{err}"
    );
}

#[test]
fn a_record_length_of_exabytes_is_an_error_not_an_allocation() {
    // Found by the fuzz replay: a damaged length field made the reader reserve 5·10^18 bytes.
    let mut bytes = std::fs::read(fixtures().join("mcap/ros2_cdr.mcap")).expect("fixture");
    // The first record follows the 8-byte magic: opcode (1 byte), then its length (u64 LE).
    bytes[9..17].copy_from_slice(&0x4B6D_0000_0000_0000u64.to_le_bytes());
    let path = scratch("length").join("length.mcap");
    std::fs::write(&path, bytes).expect("write");
    let mut r = McapFrameReader::open(&path, McapReadOptions::default()).expect("open");
    let err = r.next_frame().expect_err("refused").to_string();
    assert!(err.contains("length.mcap"), "{err}");
}

#[test]
fn a_recording_read_with_a_calibration_has_its_depth_registered() {
    use sharpy_geometry::Extrinsic;
    use sharpy_io::{DepthRegistration, RigCalibration};
    let path = fixtures().join("mcap/ros2_cdr.mcap");
    let (plain, err) = read_all(&path, opts());
    assert!(err.is_none() && !plain.is_empty());
    let k = plain[0].intrinsics;
    // One camera for both streams: registration must give the depth back, pixel for pixel but
    // where a one-pixel gap between equal neighbours is closed.
    let rig = RigCalibration {
        color: k,
        depth: k,
        depth_to_color: Extrinsic::IDENTITY,
        depth_unit_m: 0.001,
    };
    let registered = McapReadOptions {
        registration: Some(DepthRegistration::new(&rig).expect("registration")),
        ..opts()
    };
    let (frames, err) = read_all(&path, registered);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(frames.len(), plain.len());
    for (a, b) in plain.iter().zip(&frames) {
        assert_eq!(a.depth.size(), b.depth.size());
        let same = a
            .depth
            .data()
            .iter()
            .zip(b.depth.data())
            .filter(|(x, y)| x == y)
            .count();
        assert!(
            same as f64 >= 0.99 * a.depth.data().len() as f64,
            "frame {}: {same} pixels equal",
            a.index
        );
    }
    // A calibration whose depth camera has another size: the frame is refused, saying so.
    let other = RigCalibration {
        depth: sharpy_geometry::Intrinsics::new(k.fx, k.fy, k.cx, k.cy, k.width + 2, k.height).unwrap(),
        ..rig
    };
    let wrong = McapReadOptions {
        registration: Some(DepthRegistration::new(&other).expect("registration")),
        ..opts()
    };
    let (_, err) = read_all(&path, wrong);
    let e = err.expect("a size error").to_string();
    assert!(e.contains("calibration file"), "{e}");
}
