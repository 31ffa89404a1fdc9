//! Recording one 1280×720 frame with the `mcap_writer`'s recorder: colour, depth, calibration,
//! transforms, two hand meshes coloured by uncertainty and their keypoints, per chunk
//! compression. The bytes go to `/dev/null`: the bench measures the writer's CPU time, not the
//! disk (a shared machine's disk takes 60–80 MB/s once its page cache is full, below what a
//! 1280×720 stream at 30 frames/s needs even compressed). A short recording to the temp folder
//! gives each compression's size per frame.

mod common;

use common::frame;
use criterion::{Criterion, criterion_group, criterion_main};
use sharpy_hand::segments::NUM_LABELS;
use sharpy_hand::{NUM_KEYPOINTS, PerSide, Side};
use sharpy_io::{CameraEncoding, ChunkCompression, McapRecorder, MeshTopology};
use sharpy_messages::{
    Frame, HandState, HandStates, HandUncertainty, PoseAndShape, SegmentUncertainty, TrackStatus,
    Uncertainties,
};

/// Both built-in hands at half a metre, side by side, one segment flagged on each.
fn hands() -> (HandStates, Uncertainties) {
    let states = Side::BOTH
        .iter()
        .map(|&side| {
            let model = sharpy_hand::builtin::builtin_hand(side);
            let dx = if side == Side::Left { -0.12 } else { 0.12 };
            HandState {
                side,
                status: TrackStatus::Tracking,
                pose: PoseAndShape::default(),
                keypoints: [[dx, 0.0, 0.5]; NUM_KEYPOINTS],
                vertices: model
                    .v_template
                    .iter()
                    .map(|v| [v[0] as f32 + dx as f32, v[1] as f32, v[2] as f32 + 0.5])
                    .collect(),
                energy: 1.0,
                iterations: 5,
                num_matches: 1500,
            }
        })
        .collect();
    let uncertainties = Side::BOTH
        .iter()
        .map(|&side| {
            let mut segments = [SegmentUncertainty::default(); NUM_LABELS];
            segments[7].error_2d = true;
            HandUncertainty {
                side,
                segments,
                uncertain_params: [false; 23],
                uncertain_keypoints: [false; NUM_KEYPOINTS],
                wrong_observations: None,
            }
        })
        .collect();
    (
        HandStates {
            frame: 0,
            hands: states,
        },
        Uncertainties {
            frame: 0,
            hands: uncertainties,
        },
    )
}

fn bench(c: &mut Criterion) {
    let (w, h) = (1280, 720);
    let frames: Vec<Frame> = (0..4)
        .map(|n| {
            let f = frame(n, w, h);
            Frame {
                index: n,
                timestamp_ns: f.timestamp_ns,
                intrinsics: common::intrinsics(w, h),
                color: f.color,
                depth: f.depth,
                ground_truth: None,
            }
        })
        .collect();
    let (states, unc) = hands();
    let topology = PerSide::try_from_fn(MeshTopology::builtin).expect("built-in topology");
    let record = |path: &std::path::Path, compression, frames: &[Frame]| {
        let mut rec = McapRecorder::create_with(path, CameraEncoding::Foxglove, compression)
            .expect("create the recording");
        for f in frames {
            rec.write_frame(f, Some(&states), Some(&unc), &|s| Some(&topology[s]))
                .expect("write");
        }
        rec
    };
    let mut group = c.benchmark_group("mcap_write");
    group.sample_size(20);
    for compression in [
        ChunkCompression::Zstd,
        ChunkCompression::Lz4,
        ChunkCompression::None,
    ] {
        let sample = std::env::temp_dir().join(format!("sharpy-mcap-bench-{}.mcap", std::process::id()));
        record(&sample, compression, &frames).finish().expect("finish");
        let mb = std::fs::metadata(&sample).map_or(0.0, |m| m.len() as f64 / 1e6);
        let _ = std::fs::remove_file(&sample);
        eprintln!(
            "{}: {:.2} MB per frame",
            compression.name(),
            mb / frames.len() as f64
        );
        let mut rec = record(std::path::Path::new("/dev/null"), compression, &[]);
        let mut n = 0;
        group.bench_function(format!("frame_1280x720_{}", compression.name()), |b| {
            b.iter(|| {
                n += 1;
                let f = &frames[n % frames.len()];
                rec.write_frame(f, Some(&states), Some(&unc), &|s| Some(&topology[s]))
                    .expect("write")
            })
        });
        rec.finish().expect("finish");
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
