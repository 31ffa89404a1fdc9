//! The detectors' side memory: between decoding and the output, a tracked hand keeps its side and
//! stays one hand unless the network contradicts it for several frames in a row.
//!
//! The back of a right hand looks much like the palm of a left one, so a network that reads the
//! side from one frame flips all or part of a turning hand; a hand does not change chirality. But
//! a memory that only ever keeps the first side locks a wrong first reading in for good. So each
//! tracked hand carries a belief, the log-odds of "right" accumulated over frames with forgetting:
//! b_t = γ·b_{t−1} + e_t, where e_t = ±min(logit(score), E) is this frame's reading (+ right,
//! − left) and the side is the sign of b_t. With γ = 0.95 and E = 3 a hand read with full
//! confidence as one side for many frames holds its side through 13 frames of fully confident
//! contrary readings and gives way on the 14th, half a second at 30 frames/s (how long the shipped
//! model's misreadings last on the tour: training/README.md, "The shipped model").

use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{BBox, DetectedHand};

use super::decode;

/// γ: the share of the previous belief carried into the next frame.
const BELIEF_DECAY: f32 = 0.95;
/// E: one frame's reading counts at most this much (the log-odds of a score of 0.95).
const MAX_EVIDENCE: f32 = 3.0;
/// Box IoU at or above which a detection continues a previous hand.
const SAME_HAND_IOU: f32 = 0.3;
/// A detection with at least this share of its box inside a hand's box is a part of that hand
/// (when it is not a hand of its own: it continues no previous hand, or shares the other's side).
const PART_INSIDE_SHARE: f32 = 0.5;
/// …unless it is read confidently (a score above 0.82): a hand emerging from behind the other one
/// also starts inside the other's box.
const PART_MAX_EVIDENCE: f32 = 1.5;
/// When two detections end up with the same side, the weaker is a part of the stronger if its box
/// lies mostly inside the stronger's grown by this fraction of the stronger's longer side (the
/// fingers of a turning hand read as a separate patch just beyond it); else it is the other hand.
const PART_MARGIN: f32 = 0.25;

/// The side belief of the hands of the previous frame (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct SideMemory {
    tracks: Vec<Track>,
}

#[derive(Clone, Copy, Debug)]
struct Track {
    bbox: BBox,
    /// Log-odds of "right": positive right, negative left.
    belief: f32,
}

impl SideMemory {
    /// A memory with no hands in it.
    pub fn new() -> Self {
        Self::default()
    }

    /// Settles the sides of this frame's `hands` (as decoded) against the previous frame's and
    /// remembers them for the next:
    /// - a detection continues the previous hand its box overlaps most (IoU ≥ 0.3, each previous
    ///   hand continued at most once) and takes the side of the updated belief; a previous hand
    ///   that no detection overlaps so is continued by the largest detection lying mostly inside
    ///   its box (a hand fallen apart into pieces), unless that detection lies mostly inside the
    ///   box of a hand continued already;
    /// - a detection that continues no hand but lies mostly (≥ half its box) inside the previous
    ///   box of a hand another detection continues is a part of that hand, split off by a confused
    ///   side (a held ball or a finger can separate the parts; a second hand entering lies mostly
    ///   outside): it is merged into that detection;
    /// - if two hands then have the same side, the weaker belief is a part of the stronger when its
    ///   box lies mostly inside the stronger's (grown by a quarter of its longer side) and is
    ///   merged, and is the other hand, taking the other side, when it does not.
    ///
    /// A hand or part whose settled side is not the one the network read has its F's hue mirrored
    /// (the network read it as the other hand's F). Merged hands have the union box, both masks,
    /// and the larger part's F where both claim a pixel. A frame without hands empties the memory.
    /// Hands stay listed left first.
    pub fn apply(&mut self, hands: &mut Vec<DetectedHand>) {
        let parts: Vec<(DetectedHand, f32)> = hands
            .drain(..)
            .map(|h| {
                let e = evidence(&h);
                (h, e)
            })
            .collect();
        let continued = self.associate(&parts);
        let mut merged_into = vec![None; parts.len()];
        for i in 0..parts.len() {
            if continued[i].is_some() || parts[i].1.abs() >= PART_MAX_EVIDENCE {
                continue;
            }
            merged_into[i] = (0..parts.len()).find(|&j| {
                continued[j]
                    .is_some_and(|t| parts[i].0.bbox.share_inside(&self.tracks[t].bbox) >= PART_INSIDE_SHARE)
            });
        }
        let n = parts.len();
        let mut parts: Vec<Option<(DetectedHand, f32)>> = parts.into_iter().map(Some).collect();
        let mut next: Vec<(DetectedHand, f32)> = Vec::new();
        for j in 0..n {
            if merged_into[j].is_some() {
                continue;
            }
            let members: Vec<usize> = (0..n).filter(|&i| merged_into[i] == Some(j)).collect();
            let Some((first, first_e)) = &parts[j] else {
                continue;
            };
            // The merged reading: the parts' evidence weighted by their pixels.
            let (mut e, mut n_e) = (*first_e, pixels(first) as f32);
            for (part, part_e) in members.iter().filter_map(|&i| parts[i].as_ref()) {
                let n_b = pixels(part) as f32;
                e = (n_e * e + n_b * part_e) / (n_e + n_b).max(1.0);
                n_e += n_b;
            }
            let belief = continued[j].map_or(e, |t| BELIEF_DECAY * self.tracks[t].belief + e);
            // A hand that continues is taken, not copied; its parts are taken too.
            let Some((mut hand, _)) = parts[j].take() else {
                continue;
            };
            let side = side_of(belief, hand.side);
            set_side(&mut hand, side);
            for &i in &members {
                let Some((mut part, _)) = parts[i].take() else {
                    continue;
                };
                set_side(&mut part, side);
                hand = merge(&hand, &part);
            }
            next.push((hand, belief));
        }
        resolve_same_side(&mut next);
        next.sort_by_key(|(h, _)| h.side != Side::Left);
        self.tracks = next
            .iter()
            .map(|(h, belief)| Track {
                bbox: h.bbox,
                belief: *belief,
            })
            .collect();
        *hands = next.into_iter().map(|(h, _)| h).collect();
    }

    /// For each detection, the previous hand it continues: greedy by IoU (highest first, ties by
    /// order), each previous hand at most once.
    fn associate(&self, parts: &[(DetectedHand, f32)]) -> Vec<Option<usize>> {
        let mut pairs = Vec::new();
        for (i, (hand, _)) in parts.iter().enumerate() {
            for (t, track) in self.tracks.iter().enumerate() {
                let iou = decode::iou(&corners(&hand.bbox), &corners(&track.bbox));
                if iou >= SAME_HAND_IOU {
                    pairs.push((iou, i, t));
                }
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut continued = vec![None; parts.len()];
        let mut taken = vec![false; self.tracks.len()];
        for (_, i, t) in pairs {
            if continued[i].is_none() && !taken[t] {
                continued[i] = Some(t);
                taken[t] = true;
            }
        }
        // A hand that fell apart into pieces, none overlapping its previous box enough (a held
        // ball or its own turn hides the middle), is continued by its largest piece inside that
        // box; the other pieces are then merged into it as parts. Pieces of a hand that another
        // detection continues are left to that hand.
        for t in 0..self.tracks.len() {
            if taken[t] {
                continue;
            }
            let piece = (0..parts.len())
                .filter(|&i| continued[i].is_none())
                .filter(|&i| parts[i].0.bbox.share_inside(&self.tracks[t].bbox) >= PART_INSIDE_SHARE)
                .filter(|&i| {
                    !(0..self.tracks.len()).any(|u| {
                        taken[u] && parts[i].0.bbox.share_inside(&self.tracks[u].bbox) >= PART_INSIDE_SHARE
                    })
                })
                .max_by_key(|&i| (pixels(&parts[i].0), std::cmp::Reverse(i)));
            if let Some(i) = piece {
                continued[i] = Some(t);
                taken[t] = true;
            }
        }
        continued
    }
}

/// This frame's reading of a detection: ± the log-odds of its score, at most [`MAX_EVIDENCE`].
fn evidence(hand: &DetectedHand) -> f32 {
    let s = hand.score.clamp(1e-6, 1.0 - 1e-6);
    let e = (s / (1.0 - s)).ln().clamp(0.0, MAX_EVIDENCE);
    if hand.side == Side::Right { e } else { -e }
}

/// The side a belief stands for; `fallback` (the network's reading) when it is exactly undecided.
fn side_of(belief: f32, fallback: Side) -> Side {
    if belief > 0.0 {
        Side::Right
    } else if belief < 0.0 {
        Side::Left
    } else {
        fallback
    }
}

/// Two hands of one side: the weaker belief is merged into the stronger when it lies near it,
/// else it takes the other side (a person has one hand of each).
fn resolve_same_side(hands: &mut Vec<(DetectedHand, f32)>) {
    let mut k = 0;
    while k < hands.len() {
        let Some(other) = (k + 1..hands.len()).find(|&m| hands[m].0.side == hands[k].0.side) else {
            k += 1;
            continue;
        };
        let (strong, weak) = if hands[k].1.abs() >= hands[other].1.abs() {
            (k, other)
        } else {
            (other, k)
        };
        let s = &hands[strong].0;
        let grow = (PART_MARGIN * s.bbox.width().max(s.bbox.height()) as f32) as u32;
        let near = BBox {
            x0: s.bbox.x0.saturating_sub(grow),
            y0: s.bbox.y0.saturating_sub(grow),
            x1: s.bbox.x1 + grow,
            y1: s.bbox.y1 + grow,
        };
        if hands[weak].0.bbox.share_inside(&near) >= PART_INSIDE_SHARE {
            let merged = merge(&hands[strong].0, &hands[weak].0);
            hands[strong].0 = merged;
            hands.remove(weak);
        } else {
            let side = hands[weak].0.side.other();
            set_side(&mut hands[weak].0, side);
            hands[weak].1 = -hands[weak].1;
            k += 1;
        }
    }
}

/// Gives `hand` the side `side`. When that is not the side the network read, its F was read as
/// the other hand's, whose hue (signed towards the thumb) runs the other way across the hand: the
/// hue of every mask pixel is mirrored, h → 1 − h (on the tour's hand turning over a ball, read as
/// a left hand for 7 frames, this brings the hue error from 0.37–0.47 to 0.14–0.25).
fn set_side(hand: &mut DetectedHand, side: Side) {
    if hand.side == side {
        return;
    }
    hand.side = side;
    let DetectedHand {
        mask, correspondence, ..
    } = hand;
    for (f, &m) in correspondence.data_mut().iter_mut().zip(mask.data()) {
        if m == 255 {
            f[0] = 1.0 - f[0];
        }
    }
}

/// Mask pixels of a detection.
fn pixels(h: &DetectedHand) -> usize {
    h.mask.data().iter().filter(|&&m| m == 255).count()
}

/// One hand from two parts, with `a`'s side and score: the union box, both masks, F of the larger
/// part where both claim a pixel.
fn merge(a: &DetectedHand, b: &DetectedHand) -> DetectedHand {
    let (big, small) = if pixels(a) >= pixels(b) { (a, b) } else { (b, a) };
    let u = BBox {
        x0: a.bbox.x0.min(b.bbox.x0),
        y0: a.bbox.y0.min(b.bbox.y0),
        x1: a.bbox.x1.max(b.bbox.x1),
        y1: a.bbox.y1.max(b.bbox.y1),
    };
    let mut mask = Image::new(u.width(), u.height(), 0u8);
    let mut corr = Image::new(u.width(), u.height(), [0f32; 3]);
    for part in [small, big] {
        for (x, y, &m) in part.mask.pixels() {
            if m == 255 {
                let (ux, uy) = (part.bbox.x0 + x - u.x0, part.bbox.y0 + y - u.y0);
                mask.set(ux, uy, 255);
                corr.set(ux, uy, part.correspondence.get(x, y).copied().unwrap_or([0.0; 3]));
            }
        }
    }
    DetectedHand {
        side: a.side,
        score: a.score,
        bbox: u,
        mask,
        correspondence: corr,
        detector: a.detector.clone(),
        landmarks: a.landmarks.or(b.landmarks),
    }
}

/// A pixel box as `[x0, y0, x1, y1]` for [`decode::iou`].
fn corners(b: &BBox) -> [f32; 4] {
    [b.x0, b.y0, b.x1, b.y1].map(|v| v as f32)
}
