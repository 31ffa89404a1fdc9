//! The `foxglove_live` sink end to end with a WebSocket client on 127.0.0.1: the client gets
//! the server's channel advertisements (the recorder's topics), subscribes to every channel and
//! receives at least one message on each, which decodes as the advertised schema.

use foxglove::Decode;
use foxglove::schemas::{CameraCalibration, FrameTransforms, RawImage, SceneUpdate};
use sharpy_hand::Side;
use sharpy_messages::{Frame, HandState, HandStates, PoseAndShape, TrackStatus};
use sharpy_nodes::sink::foxglove_live::{LiveSink, kind};
use sharpy_nodes::source::synthetic::{Generator, HandSet, Sequence, SynthConfig};
use sharpy_runtime::{BuildContext, FrameContext, Inputs, Node, Outputs, ParamValue, Params};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::Message;
use tungstenite::client::IntoClientRequest;

fn frames() -> Vec<Frame> {
    let cfg = SynthConfig {
        sequence: Sequence::Tour,
        frames: 40,
        hands: HandSet::Right,
        width: 160,
        height: 120,
        seed: 3,
        ..SynthConfig::default()
    };
    let mut g = Generator::new(cfg).expect("generator");
    (0..40).map(|i| g.frame(i).expect("frame")).collect()
}

/// The built-in right hand at its rest pose, half a metre away.
fn states() -> HandStates {
    let model = sharpy_hand::builtin::builtin_hand(Side::Right);
    HandStates {
        frame: 0,
        hands: vec![HandState {
            side: Side::Right,
            status: TrackStatus::Tracking,
            pose: PoseAndShape::default(),
            keypoints: [[0.0, 0.0, 0.5]; 21],
            vertices: model
                .v_template
                .iter()
                .map(|v| [v[0] as f32, v[1] as f32, v[2] as f32 + 0.5])
                .collect(),
            energy: 0.0,
            iterations: 0,
            num_matches: 0,
        }],
    }
}

fn live_sink(port: u16) -> LiveSink {
    let k = kind();
    let given: BTreeMap<String, ParamValue> = [("port".to_string(), ParamValue::Int(i64::from(port)))].into();
    let params = Params::resolve(&k.params, given).expect("params");
    let ctx = BuildContext {
        node_id: "live".into(),
        out_dir: std::env::temp_dir(),
        base_dir: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."),
    };
    LiveSink::build(&ctx, &params).expect("build")
}

#[test]
fn the_live_view_listens_on_this_machine_only_by_default() {
    let k = kind();
    let host = k
        .params
        .iter()
        .find(|p| p.name == "host")
        .expect("host parameter");
    assert_eq!(host.default, Some(ParamValue::Str("127.0.0.1".into())));
    // And a sink built without parameters serves only this machine.
    let mut sink = live_sink(0);
    sink.start().expect("the server starts");
    let port = sink.port().expect("port");
    sink.finish().expect("stop");
    assert!(
        sink.summary()
            .expect("summary")
            .contains(&format!("ws://127.0.0.1:{port}"))
    );
}

#[test]
fn a_websocket_client_receives_every_advertised_channel() {
    let mut sink = live_sink(0);
    sink.start().expect("the server starts");
    let port = sink.port().expect("a bound port");
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("header"),
    );
    let (mut ws, _) = tungstenite::connect(request).expect("connect to the live view");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_millis(50)))
            .expect("timeout");
    }

    let frames = frames();
    let states = Arc::new(states());
    let k = kind();
    let deadline = Instant::now() + Duration::from_secs(20);
    // channel id → (topic, schema name); subscription id → channel id; topics received.
    let mut channels: BTreeMap<u64, (String, String)> = BTreeMap::new();
    let mut subscribed: BTreeMap<u32, u64> = BTreeMap::new();
    let mut received: BTreeSet<String> = BTreeSet::new();
    let mut n = 0;
    while received.len() < 7 {
        assert!(
            Instant::now() < deadline,
            "received only {received:?} of {channels:?}"
        );
        // One frame through the sink per round: nothing is sent until the client subscribes.
        let f = &frames[n % frames.len()];
        let fctx = FrameContext::new(n as u64, "live");
        let packets: Vec<sharpy_runtime::Packet> =
            vec![Some(Arc::new(f.clone())), Some(states.clone()), None];
        sink.process(
            &fctx,
            &Inputs::from_parts(&k.inputs, packets),
            &mut Outputs::for_specs(&[]),
        )
        .expect("process");
        n += 1;
        loop {
            match ws.read() {
                Ok(Message::Text(t)) => {
                    let v: serde_json::Value =
                        serde_json::from_str(t.as_str()).expect("JSON control message");
                    if v["op"] == "advertise" {
                        let mut subs = Vec::new();
                        for c in v["channels"].as_array().expect("channels") {
                            let id = c["id"].as_u64().expect("id");
                            let topic = c["topic"].as_str().expect("topic").to_string();
                            let schema = c["schemaName"].as_str().expect("schemaName").to_string();
                            assert_eq!(c["encoding"], "protobuf", "{topic}");
                            channels.insert(id, (topic, schema));
                            let sub = subscribed.len() as u32 + 1;
                            subscribed.insert(sub, id);
                            subs.push(serde_json::json!({"id": sub, "channelId": id}));
                        }
                        let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                        ws.send(Message::text(msg.to_string())).expect("subscribe");
                    }
                }
                Ok(Message::Binary(b)) => {
                    // Message data: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
                    if b.first() != Some(&1) || b.len() < 13 {
                        continue;
                    }
                    let sub = u32::from_le_bytes(b[1..5].try_into().expect("4 bytes"));
                    let (topic, schema) = &channels[&subscribed[&sub]];
                    let payload = &b[13..];
                    match schema.as_str() {
                        "foxglove.RawImage" => {
                            let m = RawImage::decode(payload).expect("RawImage");
                            assert_eq!((m.width, m.height), (160, 120), "{topic}");
                        }
                        "foxglove.CameraCalibration" => {
                            CameraCalibration::decode(payload).expect("CameraCalibration");
                        }
                        "foxglove.SceneUpdate" => {
                            let m = SceneUpdate::decode(payload).expect("SceneUpdate");
                            assert!(!m.entities.is_empty(), "{topic}");
                        }
                        "foxglove.FrameTransforms" => {
                            let m = FrameTransforms::decode(payload).expect("FrameTransforms");
                            assert_eq!(m.transforms.len(), 2, "world → camera → the hand");
                        }
                        other => panic!("unexpected schema {other} on {topic}"),
                    }
                    received.insert(topic.clone());
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    break;
                }
                Err(e) => panic!("websocket: {e}"),
            }
        }
    }
    let want: BTreeSet<String> = [
        "/camera/color",
        "/camera/depth",
        "/camera/calibration",
        "/hands/mesh",
        "/hands/keypoints",
        "/ground_truth/keypoints",
        "/tf",
    ]
    .map(String::from)
    .into();
    assert_eq!(received, want);
    sink.finish().expect("the server stops");
    assert!(
        sink.summary()
            .expect("summary")
            .contains(&format!("ws://127.0.0.1:{port}"))
    );
}
