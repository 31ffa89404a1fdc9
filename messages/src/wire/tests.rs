//! Round trips of every message type, and damaged bytes.

use super::*;
use crate::*;
use std::sync::Arc;

fn detected(side: Side, n: u32) -> DetectedHand {
    DetectedHand {
        side,
        score: 0.9,
        bbox: BBox {
            x0: 1,
            y0: 2,
            x1: 1 + n,
            y1: 2 + n,
        },
        mask: Image::from_fn(n, n, |x, y| ((x + y) % 2 * 255) as u8),
        correspondence: Image::from_fn(n, n, |x, y| [x as f32 / n as f32, y as f32, f32::NAN]),
        detector: Some(Arc::new(DetectorInfo {
            model: "détecteur.onnx".into(),
            model_crc32: 0x2b2f_5f21,
            calibration: Some(Calibrated2d {
                eps_2d: 0.2343,
                tau_2d: 0.5,
            }),
        })),
        // Landmarks round-trip too (one hand with, one without).
        landmarks: (side == Side::Right).then(|| Landmarks2d {
            points: std::array::from_fn(|j| [j as f32 * 1.5, 480.0 - j as f32]),
            confidence: std::array::from_fn(|j| j as f32 / 21.0),
        }),
    }
}

fn labelled(side: Side) -> LabelledHand {
    LabelledHand {
        detection: detected(side, 5),
        labels: Image::from_fn(5, 5, |x, _| x as u8),
        pixels_per_label: std::array::from_fn(|i| i as u32 * 7),
    }
}

fn pose() -> PoseAndShape {
    let mut p = PoseAndShape::default();
    p.pose_axis_angle[47] = -1.25;
    p.trans = [0.1, -0.2, 0.5];
    p.betas[9] = 2.0;
    p
}

fn round_trip<T: Wire + PartialEq + std::fmt::Debug>(msg: &T, frame: u64) {
    let bytes = encode(msg, frame, 33_000_000 * frame);
    let (env, back) = decode::<T>(&bytes).expect("decodes");
    assert_eq!(
        env,
        Envelope {
            kind: T::KIND,
            frame,
            timestamp_ns: 33_000_000 * frame
        }
    );
    // NaN != NaN: compare the encodings, which hold the exact bits.
    assert_eq!(encode(&back, frame, 33_000_000 * frame), bytes, "{:?}", T::KIND);
    // Every cut is an error, never a panic.
    for cut in [
        0,
        3,
        ENVELOPE_BYTES - 1,
        ENVELOPE_BYTES,
        bytes.len() / 2,
        bytes.len() - 1,
    ] {
        assert!(decode::<T>(&bytes[..cut]).is_err(), "{:?} cut at {cut}", T::KIND);
    }
}

#[test]
fn every_message_type_survives_the_wire_bit_for_bit() {
    let frame = Frame {
        index: 7,
        timestamp_ns: 231_000_000,
        intrinsics: Intrinsics {
            fx: 600.0,
            fy: 601.0,
            cx: 319.5,
            cy: 239.5,
            width: 8,
            height: 6,
        },
        color: Image::from_fn(8, 6, |x, y| [x as u8, y as u8, 200]),
        depth: Image::from_fn(8, 6, |x, y| (x * 100 + y) as u16),
        ground_truth: Some(GroundTruth {
            hands: vec![HandTruth {
                side: Side::Left,
                pose: Some(pose()),
                keypoints: std::array::from_fn(|k| [k as f64, 0.5, 0.25]),
                segment_visible: Some([0.5; NUM_LABELS]),
            }],
            hand_index: Some(Image::new(8, 6, 1)),
            correspondence: None,
        }),
    };
    round_trip(&frame, 7);
    round_trip(
        &Frame {
            ground_truth: None,
            ..frame
        },
        8,
    );
    let hands = Hands {
        frame: 7,
        hands: vec![detected(Side::Left, 4), detected(Side::Right, 3)],
    };
    round_trip(&hands, 7);
    round_trip(
        &Hands {
            frame: 9,
            hands: vec![],
        },
        9,
    );
    round_trip(
        &Labelled {
            frame: 7,
            hands: vec![labelled(Side::Right)],
        },
        7,
    );
    let m = HandMatches {
        labelled: labelled(Side::Left),
        c3d: vec![Match3d {
            pixel: [3, 4],
            point: [0.1, 0.2, 0.5],
            normal: [0.0, 0.0, -1.0],
            vertex: 777,
            label: 19,
            distance: 0.004,
        }],
        c2d: vec![
            Match2d {
                pixel: [1, 2],
                target: [0.25, 0.5, 0.75],
                label: 3
            };
            3
        ],
        median_depth: 0.48,
        filters: crate::MatchFilters {
            t_depth: 0.2,
            t_normal: 0.3,
            max_distance: 0.05,
        },
    };
    round_trip(
        &Matches {
            frame: 7,
            hands: vec![m],
        },
        7,
    );
    let state = HandState {
        side: Side::Right,
        status: TrackStatus::Lost,
        pose: pose(),
        keypoints: [[1.0, 2.0, 3.0]; NUM_KEYPOINTS],
        vertices: vec![[0.5, -0.5, 0.25]; 778],
        energy: 12.5,
        iterations: 9,
        num_matches: 2000,
    };
    round_trip(
        &HandStates {
            frame: 7,
            hands: vec![state],
        },
        7,
    );
    let u = HandUncertainty {
        side: Side::Left,
        segments: std::array::from_fn(|i| SegmentUncertainty {
            unobserved: i % 3 == 0,
            error_2d: i % 5 == 0,
            error_3d: false,
            visible_ratio: i as f32 / 20.0,
            error_2d_ratio: 0.1,
            error_3d_ratio: 0.0,
        }),
        uncertain_params: std::array::from_fn(|i| i % 2 == 0),
        uncertain_keypoints: [true; NUM_KEYPOINTS],
        wrong_observations: Some([false; NUM_LABELS]),
    };
    round_trip(
        &Uncertainties {
            frame: 7,
            hands: vec![u],
        },
        7,
    );
}

#[test]
fn damaged_envelopes_and_bodies_are_errors_that_say_what() {
    let msg = Hands {
        frame: 1,
        hands: vec![detected(Side::Left, 4)],
    };
    let bytes = encode(&msg, 1, 0);
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert_eq!(decode::<Hands>(&bad).unwrap_err(), WireError::Magic);
    let mut bad = bytes.clone();
    bad[4] = 9;
    assert_eq!(
        decode::<Hands>(&bad).unwrap_err(),
        WireError::Version { found: 9 }
    );
    let err = decode::<Frame>(&bytes).unwrap_err();
    assert_eq!(err.to_string(), "carries Hands, expected Frame");
    // The hand count claims 4 billion hands: refused before anything is allocated.
    let mut bad = bytes.clone();
    bad[ENVELOPE_BYTES + 8..ENVELOPE_BYTES + 12].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        decode::<Hands>(&bad).unwrap_err(),
        WireError::Truncated {
            what: "Hands.hands",
            ..
        }
    ));
    // A mask claiming 65536 × 65536 pixels.
    let at = ENVELOPE_BYTES + 8 + 4 + 1 + 4 + 16;
    let mut bad = bytes.clone();
    bad[at..at + 8].copy_from_slice(&[0, 0, 1, 0, 0, 0, 1, 0]);
    let err = decode::<Hands>(&bad).unwrap_err();
    assert!(
        matches!(
            err,
            WireError::Truncated {
                what: "DetectedHand.mask",
                ..
            }
        ),
        "{err}"
    );
    // A side byte of 7.
    let mut bad = bytes.clone();
    bad[ENVELOPE_BYTES + 12] = 7;
    assert_eq!(
        decode::<Hands>(&bad).unwrap_err(),
        WireError::Invalid {
            what: "DetectedHand.side",
            value: 7
        }
    );
    // Bytes after the last field, with the envelope's length adjusted to include them.
    let mut bad = bytes.clone();
    bad.push(0);
    let len = (bad.len() - ENVELOPE_BYTES) as u32;
    bad[ENVELOPE_BYTES - 4..ENVELOPE_BYTES].copy_from_slice(&len.to_le_bytes());
    assert_eq!(decode::<Hands>(&bad).unwrap_err(), WireError::Trailing(1));
}
