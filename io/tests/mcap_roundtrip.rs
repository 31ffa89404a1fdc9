//! MCAP round trip: frames written by the `mcap_writer` recorder come back bit-identical through
//! the `mcap_reader`; the file has its summary and index, also when the recorder was only
//! dropped (the Ctrl-C / error path).

mod common;

use common::*;
use foxglove::Decode;
use foxglove::schemas::SceneUpdate;
use sharpy_hand::Side;
use sharpy_io::{
    CameraEncoding, ChunkCompression, McapFrameReader, McapReadOptions, McapRecorder, MeshTopology,
};
use sharpy_messages::{
    Frame, GroundTruth, HandState, HandStates, HandTruth, HandUncertainty, PoseAndShape, SegmentUncertainty,
    TrackStatus, Uncertainties,
};

fn frame(i: u64) -> Frame {
    // Odd sizes and full-range values catch stride and byte-order mistakes.
    let (w, h) = (37, 23);
    Frame {
        index: i,
        timestamp_ns: 1_700_000_000_000_000_000 + i * PERIOD_NS,
        intrinsics: sharpy_geometry::Intrinsics::new(41.5, 40.25, 18.0, 11.0, w, h).expect("valid"),
        color: sharpy_geometry::Image::from_fn(w, h, |x, y| {
            [(x * 7 + i as u32) as u8, (y * 11) as u8, (x ^ y) as u8]
        }),
        depth: sharpy_geometry::Image::from_fn(w, h, |x, y| {
            ((x * 1777 + y * 313 + i as u32 * 5) % 65536) as u16
        }),
        ground_truth: Some(GroundTruth {
            hands: vec![HandTruth {
                side: Side::Right,
                pose: None,
                keypoints: [[0.01, 0.02, 0.5]; 21],
                segment_visible: None,
            }],
            ..GroundTruth::default()
        }),
    }
}

fn states(topo: &MeshTopology, n: usize) -> (HandStates, Uncertainties) {
    let state = HandState {
        side: Side::Right,
        status: TrackStatus::Tracking,
        pose: PoseAndShape {
            global_rot: [0.1, 0.2, 0.3],
            trans: [0.0, 0.0, 0.5],
            ..PoseAndShape::default()
        },
        keypoints: [[0.0, 0.0, 0.5]; 21],
        vertices: (0..n).map(|v| [v as f32 * 1e-4, 0.0, 0.5]).collect(),
        energy: 1.0,
        iterations: 3,
        num_matches: 10,
    };
    let mut segments = [SegmentUncertainty::default(); 20];
    segments[3].unobserved = true;
    segments[7].error_3d = true;
    let unc = HandUncertainty {
        side: Side::Right,
        segments,
        uncertain_params: [false; 23],
        uncertain_keypoints: [false; 21],
        wrong_observations: None,
    };
    assert_eq!(topo.labels.len(), n);
    (
        HandStates {
            frame: 0,
            hands: vec![state],
        },
        Uncertainties {
            frame: 0,
            hands: vec![unc],
        },
    )
}

fn summary(path: &std::path::Path) -> mcap::Summary {
    let bytes = std::fs::read(path).expect("read");
    mcap::Summary::read(&bytes)
        .expect("summary parses")
        .expect("file has a summary")
}

#[test]
fn images_and_intrinsics_survive_the_round_trip() {
    // Every camera encoding and chunk compression gives the frames back exactly.
    let cases = [
        (CameraEncoding::Foxglove, ChunkCompression::Zstd),
        (CameraEncoding::Foxglove, ChunkCompression::Lz4),
        (CameraEncoding::Foxglove, ChunkCompression::None),
        (CameraEncoding::Ros2, ChunkCompression::Zstd),
    ];
    for (camera, compression) in cases {
        round_trip(camera, compression);
    }
}

fn round_trip(camera: CameraEncoding, compression: ChunkCompression) {
    let topo = MeshTopology::builtin(Side::Right).expect("built-in topology");
    let (st, unc) = states(&topo, topo.labels.len());
    let dir = scratch(&format!("roundtrip-{}-{}", camera.name(), compression.name()));
    let path = dir.join("run.mcap");
    let mut rec = McapRecorder::create_with(&path, camera, compression).expect("create");
    let frames: Vec<Frame> = (0..3).map(frame).collect();
    for f in &frames {
        rec.write_frame(f, Some(&st), Some(&unc), &|_| Some(&topo))
            .expect("write");
    }
    assert_eq!(rec.meshes_skipped, 0);
    rec.finish().expect("finish");
    rec.finish().expect("finish twice is harmless");

    let mut r = McapFrameReader::open(&path, McapReadOptions::default()).expect("open");
    for f in &frames {
        let got = r.next_frame().expect("read").expect("a frame");
        assert_eq!(got.color, f.color, "{camera:?} {compression:?}");
        assert_eq!(got.depth, f.depth, "{camera:?} {compression:?}");
        assert_eq!(got.intrinsics, f.intrinsics, "{camera:?} {compression:?}");
        assert_eq!(got.timestamp_ns, f.timestamp_ns);
    }
    assert!(r.next_frame().expect("clean end").is_none());

    let s = summary(&path);
    let topics: Vec<String> = s.channels.values().map(|c| c.topic.clone()).collect();
    for t in [
        "/camera/color",
        "/camera/depth",
        "/camera/calibration",
        "/hands/mesh",
        "/hands/keypoints",
        "/tf",
    ] {
        assert!(topics.iter().any(|x| x == t), "{t} in {topics:?}");
    }
    // The camera channels carry what the encoding says (ROS 2: CDR with ros2msg schemas).
    // Every other channel is the SDK's protobuf with its schema.
    let color = s
        .channels
        .values()
        .find(|c| c.topic == "/camera/color")
        .expect("colour channel");
    let schema = color.schema.as_ref().expect("colour schema");
    match camera {
        CameraEncoding::Ros2 => {
            assert_eq!(
                (color.message_encoding.as_str(), schema.name.as_str()),
                ("cdr", "sensor_msgs/msg/Image")
            );
            assert_eq!(schema.encoding, "ros2msg");
            assert!(String::from_utf8_lossy(&schema.data).contains("MSG: std_msgs/Header"));
        }
        CameraEncoding::Foxglove => {
            assert_eq!(
                (color.message_encoding.as_str(), schema.name.as_str()),
                ("protobuf", "foxglove.RawImage")
            );
            assert_eq!(schema.encoding, "protobuf");
        }
    }
    let stats = s.stats.expect("statistics");
    for c in s.channels.values().filter(|c| !c.topic.starts_with("/camera/")) {
        let schema = c.schema.as_ref().expect("schema");
        assert_eq!(
            (c.message_encoding.as_str(), schema.encoding.as_str()),
            ("protobuf", "protobuf")
        );
    }
    // Per frame: colour, depth, calibration, transforms, mesh, keypoints, ground truth.
    assert_eq!(stats.message_count, 3 * 7);
    assert!(!s.chunk_indexes.is_empty(), "chunk index written");
    let codec = &s.chunk_indexes[0].compression;
    let want = match compression {
        ChunkCompression::Zstd => "zstd",
        ChunkCompression::Lz4 => "lz4",
        ChunkCompression::None => "",
    };
    assert_eq!(codec, want);
}

#[test]
fn mesh_is_coloured_by_segment_and_skipped_when_it_does_not_fit() {
    let topo = MeshTopology::builtin(Side::Right).expect("built-in topology");
    let (st, unc) = states(&topo, topo.labels.len());
    let dir = scratch("mesh");
    let path = dir.join("mesh.mcap");
    let mut rec = McapRecorder::create(&path).expect("create");
    rec.write_frame(&frame(0), Some(&st), Some(&unc), &|_| Some(&topo))
        .expect("write");
    let mut bad = st.clone();
    bad.hands[0].vertices.truncate(10);
    rec.write_frame(&frame(1), Some(&bad), None, &|_| Some(&topo))
        .expect("write");
    assert_eq!(rec.meshes_skipped, 1);
    rec.finish().expect("finish");

    let bytes = std::fs::read(&path).expect("read");
    let mesh: Vec<SceneUpdate> = mcap::MessageStream::new(&bytes)
        .expect("stream")
        .map(|m| m.expect("message"))
        .filter(|m| m.channel.topic == "/hands/mesh")
        .map(|m| SceneUpdate::decode(&m.data[..]).expect("protobuf SceneUpdate"))
        .collect();
    assert_eq!(mesh.len(), 2);
    let tri = &mesh[0].entities[0].triangles[0];
    let colors = &tri.colors;
    assert_eq!(colors.len(), topo.labels.len());
    assert_eq!(tri.points.len(), topo.labels.len());
    assert_eq!(tri.indices.len(), 3 * topo.faces.len());
    let color_of = |label: u8| {
        let v = topo
            .labels
            .iter()
            .position(|&l| l == label)
            .expect("label has vertices");
        colors[v].r as f32
    };
    assert_eq!(color_of(3), sharpy_io::foxglove_msgs::UNOBSERVED[0]);
    assert_eq!(color_of(7), sharpy_io::foxglove_msgs::ERROR_PRONE[0]);
    assert_eq!(color_of(0), sharpy_io::foxglove_msgs::SKIN[0]);
    assert!(mesh[1].entities.is_empty());
    // Every update first clears the topic, so a lost hand leaves the screen.
    assert!(mesh.iter().all(|u| u.deletions.len() == 1));
}

#[test]
fn dropped_recorder_still_leaves_a_valid_file() {
    let dir = scratch("dropped");
    let path = dir.join("interrupted.mcap");
    {
        let mut rec = McapRecorder::create(&path).expect("create");
        rec.write_frame(&frame(0), None, None, &|_| None).expect("write");
        // No finish: the run was interrupted and the node dropped.
    }
    let s = summary(&path);
    // Colour, depth, calibration, transforms, empty mesh and keypoint updates, ground truth.
    assert_eq!(s.stats.expect("statistics").message_count, 7);
    let mut r = McapFrameReader::open(&path, McapReadOptions::default()).expect("open");
    assert_eq!(
        r.next_frame().expect("read").expect("frame").color,
        frame(0).color
    );
}

#[test]
fn world_from_camera_maps_the_optical_axis_forward() {
    // Rotating camera z (0,0,1) by WORLD_FROM_CAMERA gives world x; camera y (down) gives −z.
    let [x, y, z, w] = sharpy_io::foxglove_msgs::WORLD_FROM_CAMERA;
    let rot = |v: [f64; 3]| {
        // v' = v + 2w(q×v) + 2 q×(q×v)
        let q = [x, y, z];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let t = cross(q, v).map(|c| 2.0 * c);
        let u = cross(q, t);
        [
            v[0] + w * t[0] + u[0],
            v[1] + w * t[1] + u[1],
            v[2] + w * t[2] + u[2],
        ]
    };
    let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(p, q)| (p - q).abs() < 1e-12);
    assert!(close(rot([0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
    assert!(close(rot([0.0, 1.0, 0.0]), [0.0, 0.0, -1.0]));
    assert!(close(rot([1.0, 0.0, 0.0]), [0.0, -1.0, 0.0]));
}

#[test]
fn a_bad_message_comes_after_the_good_frames_and_names_its_topic() {
    // foxglove JSON (base64 bytes), as other tools write it: the reader takes it too.
    use serde_json::json;
    let time = |t: u64| json!({"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000});
    let raw_image = |t: u64, w: u32, h: u32, encoding: &str, step: u32, data: &[u8]| {
        use base64::Engine;
        let data = base64::engine::general_purpose::STANDARD.encode(data);
        json!({"timestamp": time(t), "frame_id": "cam", "width": w, "height": h,
               "encoding": encoding, "step": step, "data": data})
    };
    let dir = scratch("badmsg");
    let path = dir.join("bad.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&path).expect("create"));
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .create(file)
        .expect("writer");
    let image = w
        .add_schema("foxglove.RawImage", "jsonschema", b"{}")
        .expect("schema");
    let calib = w
        .add_schema("foxglove.CameraCalibration", "jsonschema", b"{}")
        .expect("schema");
    let none = Default::default();
    let (c, d, k) = (
        w.add_channel(image, "/rgb", "json", &none).expect("ch"),
        w.add_channel(image, "/depth", "json", &none).expect("ch"),
        w.add_channel(calib, "/info", "json", &none).expect("ch"),
    );
    let mut put = |ch: u16, t: u64, data: Vec<u8>| {
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, &data).expect("write");
    };
    for i in 0..3u64 {
        let f = frame(i);
        let t = f.timestamp_ns;
        put(
            k,
            t,
            json!({"timestamp": time(t), "frame_id": "cam", "width": f.intrinsics.width,
                   "height": f.intrinsics.height, "K": [f.intrinsics.fx, 0.0, f.intrinsics.cx,
                   0.0, f.intrinsics.fy, f.intrinsics.cy, 0.0, 0.0, 1.0]})
            .to_string()
            .into_bytes(),
        );
        let rgb: Vec<u8> = f.color.data().iter().flatten().copied().collect();
        let (wd, ht) = f.color.size();
        let color = if i == 2 {
            b"{not json".to_vec()
        } else {
            raw_image(t, wd, ht, "rgb8", wd * 3, &rgb)
                .to_string()
                .into_bytes()
        };
        put(c, t, color);
        let dep: Vec<u8> = f.depth.data().iter().flat_map(|x| x.to_le_bytes()).collect();
        put(
            d,
            t,
            raw_image(t, wd, ht, "16UC1", wd * 2, &dep)
                .to_string()
                .into_bytes(),
        );
    }
    w.finish().expect("finish");
    drop(w);

    let mut r = McapFrameReader::open(&path, McapReadOptions::default()).expect("open");
    for i in 0..2 {
        let got = r.next_frame().expect("good frame").expect("a frame");
        assert_eq!(got.color, frame(i).color);
    }
    let msg = r.next_frame().expect_err("bad message").to_string();
    assert!(
        msg.contains("bad.mcap") && msg.contains("/rgb") && msg.contains("JSON RawImage"),
        "{msg}"
    );
    assert!(r.next_frame().expect("nothing after the error").is_none());
}

#[test]
fn recorded_images_decode_to_the_sdk_messages_of_the_frame() {
    // The writer appends the pixel bytes to the RawImage by hand: what a protobuf reader gets
    // back must be the SDK message built from the frame, field for field.
    use foxglove::schemas::RawImage;
    use sharpy_io::foxglove_msgs as fx;
    let dir = scratch("sdk-images");
    let path = dir.join("images.mcap");
    let mut rec = McapRecorder::create(&path).expect("create");
    let f = frame(4);
    rec.write_frame(&f, None, None, &|_| None).expect("write");
    rec.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    let image = |topic: &str| {
        let m = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .map(|m| m.expect("message"))
            .find(|m| m.channel.topic == topic)
            .expect("message on the topic");
        RawImage::decode(&m.data[..]).expect("protobuf RawImage")
    };
    assert_eq!(image("/camera/color"), fx::color_image(&f));
    assert_eq!(image("/camera/depth"), fx::depth_image(&f));
}

#[test]
fn the_shipped_foxglove_layout_names_only_topics_the_recorder_writes() {
    let layout = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/foxglove_layout.json");
    let text = std::fs::read_to_string(&layout).expect("examples/foxglove_layout.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("the layout is JSON");
    fn topics(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) if s.starts_with('/') => out.push(s.clone()),
            serde_json::Value::Object(m) => {
                for (k, v) in m {
                    if k.starts_with('/') {
                        out.push(k.clone());
                    }
                    topics(v, out);
                }
            }
            serde_json::Value::Array(a) => a.iter().for_each(|v| topics(v, out)),
            _ => {}
        }
    }
    let mut named = Vec::new();
    topics(&json, &mut named);
    assert!(named.len() >= 5, "{named:?}");

    let topo = MeshTopology::builtin(Side::Right).expect("built-in topology");
    let (st, unc) = states(&topo, topo.labels.len());
    let path = scratch("layout").join("layout.mcap");
    let mut rec = McapRecorder::create(&path).expect("create");
    rec.write_frame(&frame(0), Some(&st), Some(&unc), &|_| Some(&topo))
        .expect("write");
    rec.finish().expect("finish");
    let written: Vec<String> = summary(&path)
        .channels
        .values()
        .map(|c| c.topic.clone())
        .collect();
    for t in &named {
        assert!(
            written.contains(t),
            "the layout names {t}, the recorder writes {written:?}"
        );
    }
}

#[test]
fn a_frame_stamped_before_the_previous_one_is_skipped_and_counted() {
    let path = scratch("backwards").join("backwards.mcap");
    let mut rec = McapRecorder::create(&path).expect("create");
    // Times 0, 2, 1 (a clock jump back), 3 periods.
    for (i, k) in [0u64, 2, 1, 3].into_iter().enumerate() {
        let mut f = frame(i as u64);
        f.timestamp_ns = 1_700_000_000_000_000_000 + k * PERIOD_NS;
        rec.write_frame(&f, None, None, &|_| None).expect("write");
    }
    rec.finish().expect("finish");
    let mut r = McapFrameReader::open(&path, McapReadOptions::default()).expect("open");
    let mut got = Vec::new();
    while let Some(f) = r.next_frame().expect("read") {
        got.push(f);
    }
    // Written frames 0, 1 and 3 come back (frame 2, from the past, is skipped), as 0, 1, 2.
    assert_eq!(got.len(), 3, "the frame from the past is skipped");
    for (f, written) in got.iter().zip([0, 1, 3]) {
        assert_eq!(f.color, frame(written).color, "written frame {written}");
    }
    assert_eq!(
        got.iter().map(|f| f.index).collect::<Vec<_>>(),
        [0, 1, 2],
        "indices stay contiguous"
    );
    assert_eq!(r.skipped_backwards(), 1);
}
