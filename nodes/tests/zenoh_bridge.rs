//! The zenoh bridge nodes on 127.0.0.1: a publisher node to a subscriber node delivers every
//! message bit for bit and in order; a frame the sender never sent is delivered as an explicit
//! empty message and counted; the stream ends at the end message, or when the sender goes silent;
//! a message that is not in the wire encoding is an error naming its key.

use sharpy_messages::wire;
use sharpy_messages::{DetectedHand, Frame, Hands};
use sharpy_nodes::bridge::publish::Publisher;
use sharpy_nodes::bridge::subscribe::{SubscribeSource, empty_frame, kind as subscribe_kind};
use sharpy_nodes::source::synthetic::{Generator, HandSet, Sequence, SynthConfig};
use sharpy_runtime::{Flow, FrameContext, InputSpec, Inputs, Node, Outputs, ParamValue};
use std::collections::BTreeMap;
use std::sync::Arc;
use zenoh::Wait;

mod bridge_common;
use bridge_common::{free_port, params, text};

fn subscriber(port: u16, key: &str, timeout_s: f64) -> SubscribeSource {
    let k = subscribe_kind();
    let p = params(
        &k,
        &[
            ("key", text(key)),
            ("ports", text("frame,hands")),
            ("listen", text(&format!("tcp/127.0.0.1:{port}"))),
            ("timeout_s", ParamValue::Float(timeout_s)),
            ("start_timeout_s", ParamValue::Float(20.0)),
        ],
    )
    .expect("params");
    SubscribeSource::build(&bridge_common::ctx("bridge"), &p).expect("subscriber")
}

/// Runs the subscriber until the end of its stream: the frames and hands it delivered.
fn drain(sub: &mut SubscribeSource) -> Vec<(Frame, Hands)> {
    let specs = subscribe_kind().outputs;
    let mut got = Vec::new();
    for k in 0.. {
        let mut out = Outputs::for_specs(&specs);
        let flow = sub
            .process(
                &FrameContext::new(k, "subscribe"),
                &Inputs::from_parts(&[], vec![]),
                &mut out,
            )
            .expect("process");
        if flow == Flow::EndOfStream {
            break;
        }
        got.push((
            out.get::<Frame>("frame").expect("a frame every time").clone(),
            out.get::<Hands>("hands").expect("hands every time").clone(),
        ));
    }
    got
}

fn frames(n: u64) -> Vec<Frame> {
    let cfg = SynthConfig {
        sequence: Sequence::Tour,
        frames: n as usize,
        hands: HandSet::Right,
        width: 64,
        height: 48,
        seed: 5,
        ..SynthConfig::default()
    };
    let mut g = Generator::new(cfg).expect("generator");
    (0..n).map(|i| g.frame(i).expect("frame")).collect()
}

fn hands_of(f: &Frame) -> Hands {
    Hands {
        frame: f.index,
        hands: vec![DetectedHand {
            side: sharpy_messages::Side::Right,
            score: 0.5 + f.index as f32 / 100.0,
            bbox: sharpy_messages::BBox {
                x0: 1,
                y0: 2,
                x1: 9,
                y1: 12,
            },
            mask: sharpy_messages::Image::new(8, 10, 255),
            correspondence: sharpy_messages::Image::new(8, 10, [0.25, f32::NAN, 1.0]),
            detector: None,
            landmarks: None,
        }],
    }
}

#[test]
fn a_publisher_node_reaches_a_subscriber_node_bit_for_bit_and_in_order() {
    let port = free_port();
    let mut sub = subscriber(port, "test/bridge", 5.0);
    sub.start().expect("subscriber starts");
    let pk = sharpy_nodes::bridge::publish::kind();
    let p = params(
        &pk,
        &[
            ("key", text("test/bridge")),
            ("ports", text("frame,hands")),
            ("connect", text(&format!("tcp/127.0.0.1:{port}"))),
        ],
    )
    .expect("params");
    let mut publ = Publisher::build(&bridge_common::ctx("bridge"), &p).expect("publisher");
    let sent = frames(12);
    let sender = std::thread::spawn(move || {
        publ.start().expect("publisher starts (a subscriber is there)");
        for (k, f) in sent.iter().enumerate() {
            // Frame 5's hands input received nothing: an empty hand list goes out.
            let frame: sharpy_runtime::Packet = Some(Arc::new(f.clone()));
            let hands: sharpy_runtime::Packet = if k == 5 { None } else { Some(Arc::new(hands_of(f))) };
            let packets = vec![frame, hands, None, None, None, None];
            let inputs = Inputs::from_parts(&pk.inputs, packets);
            let mut out = Outputs::for_specs(&[]);
            publ.process(&FrameContext::new(k as u64, "publish"), &inputs, &mut out)
                .expect("send");
        }
        publ.finish().expect("finish");
        publ.summary().unwrap_or_default()
    });
    let got = drain(&mut sub);
    let summary = sender.join().expect("sender");
    sub.finish().expect("finish");
    assert!(
        summary.contains("sent 12 frames") && summary.contains("1 empty"),
        "{summary}"
    );
    let want = frames(12);
    assert_eq!(got.len(), 12);
    for (k, ((f, h), w)) in got.iter().zip(&want).enumerate() {
        // Bit for bit (F holds a NaN): compare the encodings.
        assert_eq!(wire::encode(f, 0, 0), wire::encode(w, 0, 0), "frame {k}");
        let expect = if k == 5 {
            Hands {
                frame: 5,
                hands: vec![],
            }
        } else {
            hands_of(w)
        };
        assert_eq!(wire::encode(h, 0, 0), wire::encode(&expect, 0, 0), "hands {k}");
    }
    assert_eq!(sub.warnings(), 0);
}

/// Sends raw wire messages on `key` as a publisher would (possibly skipping some).
fn raw_sender(
    port: u16,
    key: &str,
    send: impl FnOnce(&dyn Fn(&str, Vec<u8>)) + Send + 'static,
) -> std::thread::JoinHandle<()> {
    let key = key.to_string();
    std::thread::spawn(move || {
        let session = bridge_common::peer_session(port);
        let publishers: BTreeMap<&str, _> = ["frame", "hands", "end"]
            .into_iter()
            .map(|p| {
                let publ = session
                    .declare_publisher(format!("{key}/{p}"))
                    .congestion_control(zenoh::qos::CongestionControl::Block)
                    .wait()
                    .expect("publisher");
                (p, publ)
            })
            .collect();
        while !publishers["frame"]
            .matching_status()
            .wait()
            .is_ok_and(|m| m.matching())
        {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        send(&|port: &str, bytes: Vec<u8>| publishers[port].put(bytes).wait().expect("put"));
        std::thread::sleep(std::time::Duration::from_millis(200));
        drop(publishers);
        session.close().wait().expect("close");
    })
}

#[test]
fn a_frame_that_never_came_is_an_explicit_empty_message_and_counted() {
    let port = free_port();
    let mut sub = subscriber(port, "test/gaps", 5.0);
    sub.start().expect("subscriber starts");
    let fs = frames(6);
    let sender = raw_sender(port, "test/gaps", move |put| {
        for f in &fs {
            // Frame 2 is lost entirely, frame 4's hands only.
            if f.index != 2 {
                put("frame", wire::encode(f, f.index, f.timestamp_ns));
            }
            if f.index != 2 && f.index != 4 {
                put("hands", wire::encode(&hands_of(f), f.index, f.timestamp_ns));
            }
        }
        put("end", 6u64.to_le_bytes().to_vec());
    });
    let got = drain(&mut sub);
    sender.join().expect("sender");
    sub.finish().expect("finish");
    assert_eq!(got.len(), 6, "every frame, lost ones as empty ones");
    assert_eq!(got[2].0, empty_frame(2));
    assert_eq!(
        got[2].1,
        Hands {
            frame: 2,
            hands: vec![]
        }
    );
    assert!(got[4].1.hands.is_empty() && got[4].0.color.width() == 64);
    assert_eq!(got[3].0.index, 3);
    assert_eq!(sub.warnings(), 3, "frame 2 on both ports, frame 4's hands");
    let s = sub.summary().unwrap_or_default();
    assert!(
        s.contains("3 messages lost") && s.contains("frame 2") && s.contains("hands 4"),
        "{s}"
    );
}

#[test]
fn a_silent_sender_ends_the_stream_and_a_foreign_message_is_an_error() {
    let port = free_port();
    let mut sub = subscriber(port, "test/silent", 0.5);
    sub.start().expect("subscriber starts");
    let fs = frames(3);
    let sender = raw_sender(port, "test/silent", move |put| {
        for f in &fs {
            put("frame", wire::encode(f, f.index, f.timestamp_ns));
            put("hands", wire::encode(&hands_of(f), f.index, f.timestamp_ns));
        }
        // No end message: the sender just stops.
        std::thread::sleep(std::time::Duration::from_millis(1500));
    });
    let got = drain(&mut sub);
    sender.join().expect("sender");
    sub.finish().expect("finish");
    assert_eq!(got.len(), 3);
    let s = sub.summary().unwrap_or_default();
    assert!(s.contains("went silent after frame 2"), "{s}");
    assert_eq!(sub.warnings(), 1);

    let port = free_port();
    let mut sub = subscriber(port, "test/foreign", 5.0);
    sub.start().expect("subscriber starts");
    let sender = raw_sender(port, "test/foreign", |put| {
        put("frame", b"not a wire message".to_vec())
    });
    let specs = subscribe_kind().outputs;
    let mut out = Outputs::for_specs(&specs);
    let err = sub
        .process(
            &FrameContext::new(0, "subscribe"),
            &Inputs::from_parts(&[] as &[InputSpec], vec![]),
            &mut out,
        )
        .expect_err("not ours");
    sender.join().expect("sender");
    sub.finish().expect("finish");
    assert!(
        err.to_string().contains("test/foreign/frame") && err.to_string().contains("SHRP"),
        "{err}"
    );
}
