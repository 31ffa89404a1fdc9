//! Cost of MediaPipe Hands through tract on the KeypointFusion frame (1920×1080, one hand), one
//! thread: palm detection and landmarks from scratch, and one tracked hand (a landmark pass on the
//! region its previous landmarks give), full and lite landmark models. Figures and the
//! side-by-side run against MediaPipe's Python pipeline: examples/RESULTS_speed.md.

use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_geometry::Image;
use sharpy_landmarks::landmark::landmarks_to_region;
use sharpy_landmarks::{HandTracker, TrackerConfig};
use std::path::Path;

fn frame() -> Image<[u8; 3]> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/keypointfusion/rgb/000000.png");
    let rgb = image::open(&path).expect("the KeypointFusion fixture").to_rgb8();
    let (w, h) = rgb.dimensions();
    Image::from_vec(w, h, rgb.pixels().map(|p| p.0).collect()).expect("image size")
}

fn bench(c: &mut Criterion) {
    let image = frame();
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/mediapipe");
    let mut g = c.benchmark_group("mediapipe_hands_1920x1080");
    g.sample_size(20);
    let mut still = HandTracker::shipped(TrackerConfig {
        track: false,
        ..TrackerConfig::default()
    })
    .expect("shipped models");
    g.bench_function("palm_and_landmarks", |b| {
        b.iter(|| still.process(&image).expect("inference"))
    });
    // A tracked hand costs one landmark pass on the region its previous landmarks give.
    let found = still.process(&image).expect("inference");
    let region = landmarks_to_region(&found.first().expect("the fixture's hand").points);
    for (name, file) in [
        ("tracked_full", "hand_landmark_full.tflite"),
        ("tracked_lite", "hand_landmark_lite.tflite"),
    ] {
        let palm = std::fs::read(models.join("palm_detection_full.tflite")).expect("palm model");
        let landmark = std::fs::read(models.join(file)).expect("landmark model");
        let mut tracker =
            HandTracker::new(("palm", &palm), (file, &landmark), TrackerConfig::default()).expect("models");
        g.bench_function(name, |b| {
            b.iter(|| tracker.landmarks_in(&image, &region).expect("inference"))
        });
    }
    // The crop in front of every landmark pass: the region warped into the model's input.
    let mut input = Vec::new();
    g.bench_function("warp_to_tensor", |b| {
        b.iter(|| {
            sharpy_landmarks::rect::warp_to_tensor(
                &image,
                &region,
                sharpy_landmarks::landmark::LANDMARK_INPUT,
                sharpy_landmarks::rect::Border::Replicate,
                &mut input,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
