//! The per-pixel goals of the shipped learned detector, on frames the synthetic source
//! renders here with a seed never used in training (training: 1 and 2, training/evaluate.py: 999).
//!
//! Measured on the `network` node's own output (full-frame boxes, masks and F), per ground-truth
//! hand, in the node's two modes: the full frame, and the tracking crop around the true boxes.
//! Targets: mask IoU ≥ 0.85 (mean over hands), side correct ≥ 95 % of hands, mean |F − F_gt| ≤ 0.05
//! per channel inside the mask, segment labels d(F) = d(F_gt) for ≥ 85 % of the hands' pixels.
//!
//! The shipped model does not meet them yet (its card, `models/detector.md`, has its figures), so
//! the tests are ignored (not passed) and run on demand; any model can be measured with them: `SHARPY_LEARNED_MODEL=path.onnx cargo test --release -p
//! sharpy-detection --test learned_targets -- --ignored --nocapture` prints the figures.

use sharpy_detection::network::decode::DecodeConfig;
use sharpy_detection::network::{DEFAULT_ROI_MARGIN, NetworkDetector};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::{CorrespondenceSpace, PerSide, Side};
use sharpy_messages::{DetectedHand, Frame};
use sharpy_synth::{Generator, HandSet, Sequence, SynthConfig};
use std::sync::OnceLock;

mod truth_common;
use truth_common::truth_hands;

/// Held-out seed (never used for training data).
const SEED: u64 = 4242;
/// Frames rendered per mode.
const FRAMES: u64 = 100;
/// Frame size: the training data's (the network input is 160×120 either way).
const WIDTH: u32 = 320;
const HEIGHT: u32 = 240;
/// Tracking-crop margin: the node's default (relative to the hand, so the same at any frame size).
const ROI_MARGIN: f32 = DEFAULT_ROI_MARGIN as f32;

/// The figures of one mode, pooled over the rendered frames.
#[derive(Clone, Debug, Default)]
struct Figures {
    hands: usize,
    iou_sum: f64,
    side_correct: usize,
    f_abs: [f64; 3],
    f_pixels: usize,
    label_correct: usize,
    hand_pixels: usize,
}

impl Figures {
    fn mask_iou(&self) -> f64 {
        self.iou_sum / self.hands.max(1) as f64
    }
    fn side_accuracy(&self) -> f64 {
        self.side_correct as f64 / self.hands.max(1) as f64
    }
    fn f_error(&self) -> [f64; 3] {
        self.f_abs.map(|s| s / self.f_pixels.max(1) as f64)
    }
    fn label_accuracy(&self) -> f64 {
        self.label_correct as f64 / self.hand_pixels.max(1) as f64
    }
}

/// The model under test: `SHARPY_LEARNED_MODEL` when set, else the shipped one.
fn detector() -> NetworkDetector {
    match std::env::var("SHARPY_LEARNED_MODEL") {
        Ok(path) => NetworkDetector::load(
            std::path::Path::new(&path),
            160,
            120,
            DecodeConfig::default(),
            ROI_MARGIN,
        )
        .unwrap_or_else(|e| panic!("SHARPY_LEARNED_MODEL: {e}")),
        Err(_) => NetworkDetector::shipped(DecodeConfig::default(), ROI_MARGIN)
            .expect("this build ships no detector model")
            .unwrap_or_else(|e| panic!("{e}")),
    }
}

/// The held-out frames: both hands, random poses, shapes and looks, sensor noise.
fn held_out() -> SynthConfig {
    SynthConfig {
        sequence: Sequence::Random,
        frames: FRAMES as usize,
        hands: HandSet::Both,
        width: WIDTH,
        height: HEIGHT,
        seed: SEED,
        noise: true,
        randomize: true,
        random_shape: true,
        ..SynthConfig::default()
    }
}

/// Whether detection `d` covers frame pixel (x, y); its F there.
fn at(d: &DetectedHand, x: u32, y: u32) -> Option<[f32; 3]> {
    if !d.bbox.contains(x, y) {
        return None;
    }
    let (u, v) = (x - d.bbox.x0, y - d.bbox.y0);
    (d.mask.get(u, v) == Some(&255)).then(|| d.correspondence.get(u, v).copied().unwrap_or([0.0; 3]))
}

/// Adds one frame's hands to `fig`.
fn score_frame(
    frame: &Frame,
    dets: &[DetectedHand],
    spaces: &PerSide<CorrespondenceSpace>,
    fig: &mut Figures,
) {
    let gt = frame.ground_truth.as_ref().expect("truth");
    let index = gt.hand_index.as_ref().expect("hand index");
    let corr = gt.correspondence.as_ref().expect("correspondence");
    for (k, truth) in gt.hands.iter().enumerate() {
        let value = (k + 1) as u8;
        let pixels: Vec<(u32, u32)> = index
            .pixels()
            .filter(|p| *p.2 == value)
            .map(|p| (p.0, p.1))
            .collect();
        if pixels.is_empty() {
            continue;
        }
        fig.hands += 1;
        let space = &spaces[truth.side];
        // Side: the detection overlapping the hand most (evaluate.py: the majority label inside it).
        let overlap = |d: &DetectedHand| pixels.iter().filter(|&&(x, y)| at(d, x, y).is_some()).count();
        let best = dets.iter().max_by_key(|d| overlap(d)).filter(|d| overlap(d) > 0);
        fig.side_correct += best.is_some_and(|d| d.side == truth.side) as usize;
        // Mask IoU and F against the detection of the hand's own side.
        let Some(own) = dets.iter().find(|d| d.side == truth.side) else {
            fig.hand_pixels += pixels.len();
            continue;
        };
        let mut inter = 0usize;
        for &(x, y) in &pixels {
            fig.hand_pixels += 1;
            let Some(f) = at(own, x, y) else { continue };
            inter += 1;
            let g = corr.get(x, y).copied().unwrap_or([0.0; 3]);
            for c in 0..3 {
                fig.f_abs[c] += (f[c] - g[c]).abs() as f64;
            }
            fig.f_pixels += 1;
            fig.label_correct += (space.label_of(f) == space.label_of(g)) as usize;
        }
        let predicted = own.mask.data().iter().filter(|&&m| m == 255).count();
        fig.iou_sum += inter as f64 / (predicted + pixels.len() - inter) as f64;
    }
}

/// Renders the held-out frames once and scores both modes: (full frame, tracking crop).
fn figures() -> &'static (Figures, Figures) {
    static FIGURES: OnceLock<(Figures, Figures)> = OnceLock::new();
    FIGURES.get_or_init(|| {
        let det = detector();
        let spaces = PerSide::from_fn(|s| CorrespondenceSpace::new(&builtin_hand(s)).expect("space"));
        let mut generator = Generator::new(held_out()).expect("generator");
        let (mut full, mut roi) = (Figures::default(), Figures::default());
        for i in 0..FRAMES {
            let frame = generator.frame(i).expect("frame");
            let (hands, _) = det.detect(&frame.color, &frame.depth, None).expect("detect");
            score_frame(&frame, &hands, &spaces, &mut full);
            let previous = truth_hands(&frame, frame.index);
            let (hands, _) = det
                .detect(&frame.color, &frame.depth, Some(&previous))
                .expect("detect");
            score_frame(&frame, &hands, &spaces, &mut roi);
        }
        for (name, f) in [("full frame", &full), ("tracking crop", &roi)] {
            let e = f.f_error();
            eprintln!(
                "{name}: {} hands, mask IoU {:.3}, side {:.1} %, |F − F_gt| {:.3} {:.3} {:.3}, d(F) {:.1} %",
                f.hands,
                f.mask_iou(),
                100.0 * f.side_accuracy(),
                e[0],
                e[1],
                e[2],
                100.0 * f.label_accuracy()
            );
        }
        (full, roi)
    })
}

#[test]
#[ignore = "goals the shipped model does not meet yet (models/detector.md); run on demand"]
fn learned_detector_finds_the_hands_and_their_sides() {
    let (full, roi) = figures();
    for (name, f) in [("full frame", full), ("tracking crop", roi)] {
        assert!(f.hands >= 100, "{name}: only {} visible hands", f.hands);
        assert!(
            f.mask_iou() >= 0.85,
            "{name}: mask IoU {:.3} < 0.85",
            f.mask_iou()
        );
        assert!(
            f.side_accuracy() >= 0.95,
            "{name}: side {:.3} < 0.95",
            f.side_accuracy()
        );
    }
}

#[test]
#[ignore = "goals the shipped model does not meet yet (models/detector.md); run on demand"]
fn learned_detector_regresses_the_correspondences() {
    let (full, roi) = figures();
    for (name, f) in [("full frame", full), ("tracking crop", roi)] {
        let e = f.f_error();
        assert!(
            e.iter().all(|&c| c <= 0.05),
            "{name}: mean |F − F_gt| {e:?} > 0.05"
        );
        assert!(
            f.label_accuracy() >= 0.85,
            "{name}: d(F) correct {:.3} < 0.85",
            f.label_accuracy()
        );
    }
}

/// d(F) accuracy of F_gt itself after it passes through a coarse grid: per hand, F_gt averaged
/// over the hand's pixels in each `cell`×`cell` block, then interpolated back bilinearly (weights
/// renormalised over cells the hand covers, i.e. with a perfect mask). This bounds what a network
/// whose finest output is that grid can reach, however well trained.
fn grid_ceiling(frame: &Frame, space_of: impl Fn(Side) -> CorrespondenceSpace, cell: u32) -> (usize, usize) {
    let gt = frame.ground_truth.as_ref().expect("truth");
    let index = gt.hand_index.as_ref().expect("hand index");
    let corr = gt.correspondence.as_ref().expect("correspondence");
    let (w, h) = index.size();
    let (gw, gh) = (w.div_ceil(cell), h.div_ceil(cell));
    let (mut correct, mut total) = (0, 0);
    for (k, truth) in gt.hands.iter().enumerate() {
        let value = (k + 1) as u8;
        let space = space_of(truth.side);
        let mut sum = vec![[0.0f64; 4]; (gw * gh) as usize];
        for (x, y, &v) in index.pixels() {
            if v == value {
                let g = corr.get(x, y).copied().unwrap_or([0.0; 3]);
                let s = &mut sum[((y / cell) * gw + x / cell) as usize];
                for c in 0..3 {
                    s[c] += g[c] as f64;
                }
                s[3] += 1.0;
            }
        }
        let cellf = cell as f64;
        for (x, y, &v) in index.pixels() {
            if v != value {
                continue;
            }
            let gx = ((x as f64 + 0.5) / cellf - 0.5).clamp(0.0, (gw - 1) as f64);
            let gy = ((y as f64 + 0.5) / cellf - 0.5).clamp(0.0, (gh - 1) as f64);
            let (x0, y0) = (gx.floor() as u32, gy.floor() as u32);
            let (fx, fy) = (gx - x0 as f64, gy - y0 as f64);
            let mut acc = [0.0f64; 3];
            let mut wsum = 0.0;
            for (dx, dy, b) in [
                (0, 0, (1.0 - fx) * (1.0 - fy)),
                (1, 0, fx * (1.0 - fy)),
                (0, 1, (1.0 - fx) * fy),
                (1, 1, fx * fy),
            ] {
                let (cx, cy) = ((x0 + dx).min(gw - 1), (y0 + dy).min(gh - 1));
                let s = sum[(cy * gw + cx) as usize];
                if s[3] > 0.0 {
                    for c in 0..3 {
                        acc[c] += b * s[c] / s[3];
                    }
                    wsum += b;
                }
            }
            let f = acc.map(|a| (a / wsum.max(1e-12)) as f32);
            let g = corr.get(x, y).copied().unwrap_or([0.0; 3]);
            correct += (space.label_of(f) == space.label_of(g)) as usize;
            total += 1;
        }
    }
    (correct, total)
}

#[test]
#[ignore = "analysis: prints the d(F) ceiling of a network's output grid on the held-out frames"]
fn segment_label_ceiling_of_the_output_grid() {
    let spaces = PerSide::from_fn(|s| CorrespondenceSpace::new(&builtin_hand(s)).expect("space"));
    let space_of = |side: Side| spaces[side].clone();
    let mut generator = Generator::new(held_out()).expect("generator");
    let frames: Vec<Frame> = (0..FRAMES).map(|i| generator.frame(i).expect("frame")).collect();
    for cell in [1, 2, 4, 8] {
        let (mut c, mut t) = (0, 0);
        for f in &frames {
            let (a, b) = grid_ceiling(f, space_of, cell);
            c += a;
            t += b;
        }
        eprintln!(
            "grid cell {cell} px of {WIDTH}x{HEIGHT} (network output {}x{}): d(F) correct at best {:.1} % of {t} hand pixels",
            WIDTH / cell,
            HEIGHT / cell,
            100.0 * c as f64 / t.max(1) as f64
        );
    }
}
