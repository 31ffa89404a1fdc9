//! The `network` detector node's cost per 640×480 frame (target: under 20 ms with the ROI crop on
//! 2 cores): crop + resize, tract inference, decoding and the full-frame masks, full frame and ROI.
//!
//! Any model of the `dense` layout at 160×120 works: `SHARPY_NETWORK_MODEL=path.onnx cargo bench -p
//! sharpy-detection --bench network`; without it, the shipped model (when this build has one). Each
//! case runs with the node's default 1 inference thread and with 2 (`threads: 2`).

use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_detection::network::decode::DecodeConfig;
use sharpy_detection::network::{DEFAULT_ROI_MARGIN, NetworkDetector};
use sharpy_synth::{Generator, HandSet, Sequence, SynthConfig};
use std::hint::black_box;

#[path = "../tests/truth_common/mod.rs"]
mod truth_common;
use truth_common::truth_hands;

fn detector() -> Option<NetworkDetector> {
    match std::env::var("SHARPY_NETWORK_MODEL") {
        Ok(path) => Some(
            NetworkDetector::load(
                std::path::Path::new(&path),
                160,
                120,
                DecodeConfig::default(),
                DEFAULT_ROI_MARGIN as f32,
            )
            .unwrap_or_else(|e| panic!("SHARPY_NETWORK_MODEL: {e}")),
        ),
        Err(_) => NetworkDetector::shipped(DecodeConfig::default(), DEFAULT_ROI_MARGIN as f32)
            .map(|r| r.unwrap_or_else(|e| panic!("{e}"))),
    }
}

fn bench(c: &mut Criterion) {
    let Some(det1) = detector() else {
        eprintln!("network bench: no model (set SHARPY_NETWORK_MODEL=path.onnx; this build ships none)");
        return;
    };
    // A tracking-sequence frame at 640×480 with the right hand.
    let cfg = SynthConfig {
        sequence: Sequence::Tour,
        frames: 100,
        hands: HandSet::Right,
        width: 640,
        height: 480,
        seed: 5,
        ..SynthConfig::default()
    };
    let frame = Generator::new(cfg).expect("generator").frame(40).expect("frame");
    let previous = truth_hands(&frame, 39);
    let roi = det1.roi(640, 480, Some(&previous));
    eprintln!(
        "network bench: ROI crop {}×{} of 640×480 (previous box ± {DEFAULT_ROI_MARGIN} of its longer side)",
        roi.width, roi.height
    );
    let det2 = detector().expect("model").with_threads(2).expect("2 threads");
    for det in [&det1, &det2] {
        let threads = det.threads();
        c.bench_function(&format!("network 640x480 full frame, {threads} threads"), |b| {
            b.iter(|| {
                det.detect(black_box(&frame.color), &frame.depth, None)
                    .expect("detect")
            })
        });
        c.bench_function(&format!("network 640x480 ROI crop, {threads} threads"), |b| {
            b.iter(|| {
                det.detect(black_box(&frame.color), &frame.depth, Some(&previous))
                    .expect("detect")
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
