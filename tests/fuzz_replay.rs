//! The fuzz targets' short, fixed-seed run that every test run makes: each target of
//! `tests/fuzz_targets` gets its seeds (committed fixtures and inputs made here) and a few hundred
//! deterministic mutations of them (bit flips, truncations, zeroed and spliced blocks, random
//! bytes), and must not panic. The seeds are also written to `target/fuzz-seeds/TARGET/`, where
//! `fuzz/run.sh` takes its starting corpora from. Coverage-guided runs: `fuzz/run.sh`.

mod fuzz_targets;

use fuzz_targets::TARGETS;
use sharpy_rng::SplitMix64;
use std::path::Path;

/// Mutations per seed.
const MUTATIONS: usize = 120;

fn mutate(seed: &[u8], other: &[u8], rng: &mut SplitMix64) -> Vec<u8> {
    let mut m = seed.to_vec();
    match rng.index(6) {
        0 => {
            for _ in 0..1 + rng.index(8) {
                if !m.is_empty() {
                    let i = rng.index(m.len());
                    m[i] ^= 1 << rng.index(8);
                }
            }
        }
        1 => m.truncate(rng.index(m.len() + 1)),
        2 => {
            if !m.is_empty() {
                let start = rng.index(m.len());
                let end = (start + 1 + rng.index(256)).min(m.len());
                m[start..end].fill(0);
            }
        }
        3 => {
            // A block of another seed spliced in.
            if !other.is_empty() && !m.is_empty() {
                let from = rng.index(other.len());
                let len = (1 + rng.index(512)).min(other.len() - from);
                let at = rng.index(m.len());
                m.splice(at..at, other[from..from + len].iter().copied());
            }
        }
        4 => {
            // A byte set to an extreme value (lengths and counts in headers).
            if !m.is_empty() {
                let i = rng.index(m.len());
                m[i] = [0x00, 0xff, 0x7f, 0x80][rng.index(4)];
            }
        }
        _ => {
            m = (0..rng.index(300)).map(|_| rng.next_u64() as u8).collect();
        }
    }
    m
}

/// Inputs made here for the targets without a committed fixture.
fn made_seeds(target: &str) -> Vec<Vec<u8>> {
    use sharpy_hand::{PerSide, Side, builtin::builtin_hand};
    match target {
        "set" => vec![
            b"source.frames=5\nsource.sequence=fist\noracle.occlusion_bleed=2\njsonl.file=\"x.jsonl\""
                .to_vec(),
        ],
        "npy" => vec![
            sharpy_hand::npy::write_npy_f64(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            sharpy_hand::npy::write_npy_i64(&[4], &[0, -1, 2, 3]),
        ],
        "npz" => vec![
            sharpy_hand::npz::save_npz_bytes(&builtin_hand(Side::Right)).expect("the built-in hand saves"),
        ],
        "camera_message" => {
            let k = sharpy_geometry::Intrinsics::new(40.0, 40.0, 16.0, 12.0, 4, 3).expect("valid");
            vec![
                sharpy_io::ros2_msgs::image(7, "camera", (4, 3), "rgb8", 12, |d| d.fill(9)),
                sharpy_io::ros2_msgs::camera_info(7, "camera", &k),
                br#"{"timestamp":{"sec":1,"nsec":2},"width":2,"height":1,"encoding":"16UC1","step":4,"data":"AQIDBA=="}"#.to_vec(),
                {
                    use foxglove::Encode;
                    let mut b = Vec::new();
                    sharpy_io::foxglove_msgs::calibration(7, &k).encode(&mut b).expect("encodes");
                    b
                },
            ]
        }
        "jsonl" => {
            let frame = sharpy_messages::Frame {
                index: 0,
                timestamp_ns: 1,
                intrinsics: sharpy_geometry::Intrinsics::new(40.0, 40.0, 16.0, 12.0, 32, 24).expect("valid"),
                color: sharpy_geometry::Image::new(32, 24, [0; 3]),
                depth: sharpy_geometry::Image::new(32, 24, 0),
                ground_truth: None,
            };
            let row = sharpy_io::Row::new(&frame, None, None);
            vec![
                format!(
                    "{}\n{}\n",
                    serde_json::to_string(&row).expect("json"),
                    serde_json::to_string(&row).expect("json")
                )
                .into_bytes(),
            ]
        }
        "prior" => {
            let path = std::env::temp_dir().join(format!("sharpy-fuzz-prior-{}.json", std::process::id()));
            sharpy_hand::prior::PosePrior::builtin()
                .save(&path)
                .expect("the built-in prior saves");
            let prior = std::fs::read(&path).expect("read back");
            let _ = std::fs::remove_file(&path);
            let corpus = serde_json::to_vec(&sharpy_hand::prior::builtin_corpus(3, 1)).expect("json");
            let _ = PerSide::new(0, 0);
            vec![prior, corpus]
        }
        // Any bytes are a valid choice sequence; fixed pseudo-random ones of a few lengths.
        "graph_structured" | "mcap_structured" => [64usize, 512, 4096]
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                let mut rng = SplitMix64(0xC0FFEE + i as u64);
                (0..n).map(|_| rng.next_u64() as u8).collect()
            })
            .collect(),
        "wire" => wire_seeds(),
        _ => Vec::new(),
    }
}

/// One encoded message of each kind the zenoh bridge sends (frame 7, with content in every
/// variable-length field the decoders check).
fn wire_seeds() -> Vec<Vec<u8>> {
    use sharpy_messages::wire::encode;
    use sharpy_messages::*;
    let (w, h) = (6, 4);
    let frame = Frame {
        index: 7,
        timestamp_ns: 7_000,
        intrinsics: Intrinsics::new(8.0, 8.0, 3.0, 2.0, w, h).expect("valid"),
        color: Image::from_fn(w, h, |x, y| [x as u8, y as u8, 9]),
        depth: Image::from_fn(w, h, |x, y| (500 + x + y) as u16),
        ground_truth: Some(GroundTruth {
            hands: vec![HandTruth {
                side: Side::Right,
                pose: None,
                keypoints: [[0.0, 0.0, 0.5]; 21],
                segment_visible: None,
            }],
            ..GroundTruth::default()
        }),
    };
    let detected = DetectedHand {
        side: Side::Left,
        score: 0.5,
        bbox: BBox {
            x0: 1,
            y0: 1,
            x1: 4,
            y1: 3,
        },
        mask: Image::new(3, 2, 255),
        correspondence: Image::new(3, 2, [0.5; 3]),
        detector: None,
        landmarks: None,
    };
    let hands = Hands {
        frame: 7,
        hands: vec![detected],
    };
    let states = HandStates {
        frame: 7,
        hands: vec![HandState {
            side: Side::Right,
            status: TrackStatus::Tracking,
            pose: PoseAndShape::default(),
            keypoints: [[0.0; 3]; 21],
            vertices: vec![[0.0, 0.0, 0.5]; 3],
            energy: 1.0,
            iterations: 2,
            num_matches: 4,
        }],
    };
    vec![
        encode(&frame, 7, 7_000),
        encode(&hands, 7, 7_000),
        encode(&Labelled::default(), 7, 7_000),
        encode(&Matches::default(), 7, 7_000),
        encode(&states, 7, 7_000),
        encode(&Uncertainties::default(), 7, 7_000),
    ]
}

fn seeds(target: &str, files: &[&str]) -> Vec<Vec<u8>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut seeds: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(root.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect();
    seeds.extend(made_seeds(target));
    assert!(!seeds.is_empty(), "{target}: no seed");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("../fuzz-seeds")
        .join(target);
    std::fs::create_dir_all(&dir).expect("seed folder");
    for (i, s) in seeds.iter().enumerate() {
        std::fs::write(dir.join(format!("seed-{i}")), s).expect("seed file");
    }
    seeds
}

#[test]
fn every_parser_survives_its_fixed_seed_mutations() {
    for (t, (name, target, files)) in TARGETS.iter().enumerate() {
        let seeds = seeds(name, files);
        let mut rng = SplitMix64(0x5EED ^ t as u64);
        for (i, seed) in seeds.iter().enumerate() {
            target(seed);
            let other = &seeds[(i + 1) % seeds.len()];
            // The slow targets (model loading) get fewer mutations.
            let n = if *name == "onnx" { MUTATIONS / 6 } else { MUTATIONS };
            for _ in 0..n {
                let input = mutate(seed, other, &mut rng);
                target(&input);
            }
        }
    }
}
