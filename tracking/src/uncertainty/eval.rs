//! Does the uncertainty test work? Per segment and frame, its flags against the ground truth of a
//! synthetic sequence: a segment is truly unreliable when its keypoint is off by more than a
//! threshold (15 mm), when too little of it is visible (ground-truth visible fraction < τ_v), or
//! when its observations are wrong: more than half of the pixels the detector labels with the
//! segment show, in the ground truth, another segment or no hand ([`wrong_observations`]; a
//! finger mistaken for its neighbour is scored with this).
//!
//! Two readings of "flagged" are counted side by side: the segment's own flag (paper §5) and the
//! chain flag of its keypoint (`uncertain_keypoints`: the segment or a more proximal one of its
//! finger), because a finger segment whose parent is unobserved is misplaced without being wrong
//! itself. The `uncertainty` node accumulates an [`UncertaintyEval`] whenever frames carry ground
//! truth and prints [`UncertaintyEval::table`] as its run summary.

use super::segment_keypoint;
use serde::Serialize;
use sharpy_geometry::Image;
use sharpy_hand::CorrespondenceSpace;
use sharpy_hand::NUM_KEYPOINTS;
use sharpy_hand::segments::NUM_LABELS;
use sharpy_messages::results::Row;
use sharpy_messages::{BBox, HandTruth, HandUncertainty};
use thiserror::Error;

/// The observation truth of one detection: per segment, whether more than half of the pixels
/// that `labels` (the detector's d(F) over `bbox`) gives the segment show, in the ground truth,
/// another segment or no hand. `hand_index` and `truth_f` are the frame's ground-truth hand index
/// (`hand` = this hand's value) and correspondence image; `space` decodes the true labels.
pub fn wrong_observations(
    labels: &Image<u8>,
    bbox: &BBox,
    hand_index: &Image<u8>,
    hand: u8,
    truth_f: &Image<[f32; 3]>,
    space: &CorrespondenceSpace,
) -> [bool; NUM_LABELS] {
    let mut total = [0usize; NUM_LABELS];
    let mut wrong = [0usize; NUM_LABELS];
    for (x, y, &l) in labels.pixels() {
        let l = l as usize;
        if l >= NUM_LABELS {
            continue;
        }
        total[l] += 1;
        let (fx, fy) = (bbox.x0 + x, bbox.y0 + y);
        let truth = (hand_index.get(fx, fy) == Some(&hand))
            .then(|| truth_f.get(fx, fy).map(|&c| space.label_of(c)))
            .flatten();
        if truth != Some(l as u8) {
            wrong[l] += 1;
        }
    }
    std::array::from_fn(|l| 2 * wrong[l] > total[l])
}

/// A 2×2 table of flagged vs truly unreliable.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Confusion {
    /// Flagged and unreliable.
    pub true_pos: u64,
    /// Flagged but reliable.
    pub false_pos: u64,
    /// Not flagged but unreliable.
    pub false_neg: u64,
    /// Not flagged and reliable.
    pub true_neg: u64,
}

impl Confusion {
    /// Adds one judgement.
    pub fn add(&mut self, flagged: bool, unreliable: bool) {
        match (flagged, unreliable) {
            (true, true) => self.true_pos += 1,
            (true, false) => self.false_pos += 1,
            (false, true) => self.false_neg += 1,
            (false, false) => self.true_neg += 1,
        }
    }
    /// TP / (TP + FN); `None` without unreliable segments.
    pub fn recall(&self) -> Option<f64> {
        frac(self.true_pos, self.true_pos + self.false_neg)
    }
    /// TP / (TP + FP); `None` without flags.
    pub fn precision(&self) -> Option<f64> {
        frac(self.true_pos, self.true_pos + self.false_pos)
    }
    /// Total judgements.
    pub fn total(&self) -> u64 {
        self.true_pos + self.false_pos + self.false_neg + self.true_neg
    }
}

fn frac(a: u64, b: u64) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

/// Thresholds of the ground-truth side.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TruthCriteria {
    /// A segment whose keypoint is farther than this from the truth is unreliable (m).
    pub keypoint_error: f64,
    /// A segment with a smaller ground-truth visible fraction is unreliable (τ_v).
    pub visible: f64,
}

impl Default for TruthCriteria {
    fn default() -> Self {
        Self {
            keypoint_error: 0.015,
            visible: super::UncertaintyConfig::default().tau_v,
        }
    }
}

/// Flags vs truth over a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct UncertaintyEval {
    /// Ground-truth thresholds used.
    pub criteria: TruthCriteria,
    /// Hand-frames judged.
    pub hand_frames: u64,
    /// With each segment's own flag.
    pub segment: Confusion,
    /// With the chain flag of the segment's keypoint.
    pub chain: Confusion,
    /// Segments visible in the truth (visible fraction ≥ τ_v), and how many of them were flagged.
    pub visible_segments: u64,
    /// Of `visible_segments`, flagged by their own flag.
    pub visible_flagged: u64,
    /// Per segment label: (flagged, unreliable) counts, for the per-segment breakdown.
    pub per_label: Vec<(u64, u64)>,
}

impl UncertaintyEval {
    /// An empty evaluation.
    pub fn new(criteria: TruthCriteria) -> Self {
        Self {
            criteria,
            per_label: vec![(0, 0); NUM_LABELS],
            ..Self::default()
        }
    }

    /// Whether segment `seg` of an estimate with keypoints `est` is truly unreliable; `wrong`
    /// is the observation truth ([`wrong_observations`]) where known.
    pub fn unreliable(
        &self,
        seg: u8,
        est: &[[f64; 3]; NUM_KEYPOINTS],
        truth: &HandTruth,
        wrong: Option<&[bool; NUM_LABELS]>,
    ) -> bool {
        let hidden = truth
            .segment_visible
            .as_ref()
            .and_then(|v| v.get(seg as usize))
            .is_some_and(|&v| (v as f64) < self.criteria.visible);
        let k = segment_keypoint(seg);
        let d = (0..3)
            .map(|a| (est[k][a] - truth.keypoints[k][a]).powi(2))
            .sum::<f64>()
            .sqrt();
        let observed_wrong = wrong.and_then(|w| w.get(seg as usize)).copied().unwrap_or(false);
        hidden || d > self.criteria.keypoint_error || observed_wrong
    }

    /// Adds one hand-frame: the verdict, the estimate's keypoints and the matching truth.
    pub fn add(&mut self, verdict: &HandUncertainty, est: &[[f64; 3]; NUM_KEYPOINTS], truth: &HandTruth) {
        self.hand_frames += 1;
        if self.per_label.len() < NUM_LABELS {
            self.per_label.resize(NUM_LABELS, (0, 0));
        }
        for (l, seg) in verdict.segments.iter().enumerate() {
            let bad = self.unreliable(l as u8, est, truth, verdict.wrong_observations.as_ref());
            let own = seg.uncertain();
            let chain = verdict
                .uncertain_keypoints
                .get(segment_keypoint(l as u8))
                .copied()
                .unwrap_or(own)
                || own;
            self.segment.add(own, bad);
            self.chain.add(chain, bad);
            let visible = truth
                .segment_visible
                .as_ref()
                .and_then(|v| v.get(l))
                .is_none_or(|&v| (v as f64) >= self.criteria.visible);
            if visible {
                self.visible_segments += 1;
                self.visible_flagged += own as u64;
            }
            self.per_label[l].0 += own as u64;
            self.per_label[l].1 += bad as u64;
        }
    }

    /// Flagged fraction of the truly visible segments (the clean-sequence false-alarm rate).
    pub fn visible_flag_rate(&self) -> Option<f64> {
        frac(self.visible_flagged, self.visible_segments)
    }

    /// A printable table.
    pub fn table(&self) -> String {
        let pct = |x: Option<f64>| x.map_or("   n/a".to_string(), |v| format!("{:5.1} %", 100.0 * v));
        let row = |name: &str, c: &Confusion| {
            format!(
                "  {name:<8} {:>7} {:>7} {:>7} {:>7}   {}   {}\n",
                c.true_pos,
                c.false_pos,
                c.false_neg,
                c.true_neg,
                pct(c.recall()),
                pct(c.precision())
            )
        };
        let mut s = format!(
            "uncertainty vs truth: {} hand-frames × 20 segments (unreliable: keypoint error > {:.0} mm, visible < {:.2}, or its observations mostly wrong)\n",
            self.hand_frames,
            1000.0 * self.criteria.keypoint_error,
            self.criteria.visible
        );
        s += "  flag          TP      FP      FN      TN    recall  precision\n";
        s += &row("segment", &self.segment);
        s += &row("chain", &self.chain);
        s += &format!(
            "  visible segments flagged: {} of {} ({})",
            self.visible_flagged,
            self.visible_segments,
            pct(self.visible_flag_rate())
        );
        s
    }
}

/// A results row whose hand cannot be scored: a per-segment or per-keypoint list of the wrong
/// length.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("frame {frame}, {hand}: `{field}` has {got} entries, expected {expected}")]
pub struct RowFieldError {
    /// The row's frame index.
    pub frame: u64,
    /// Which hand: `left hand`, `true right hand`, …
    pub hand: String,
    /// The field.
    pub field: &'static str,
    /// Entries present.
    pub got: usize,
    /// Entries expected.
    pub expected: usize,
}

/// The uncertainty evaluation recomputed from the rows of a results file (`sharpy eval` prints
/// it): every estimated hand with per-segment verdicts and a ground-truth hand of the same side
/// counts. `None` when no row carries both.
pub fn evaluate_rows<'a>(
    rows: impl IntoIterator<Item = &'a Row>,
    criteria: TruthCriteria,
) -> Result<Option<UncertaintyEval>, RowFieldError> {
    // A per-segment or per-keypoint list of the row as its fixed-size array.
    fn sized<T: Copy, const N: usize>(
        frame: u64,
        hand: &str,
        field: &'static str,
        v: &[T],
    ) -> Result<[T; N], RowFieldError> {
        <[T; N]>::try_from(v).map_err(|_| RowFieldError {
            frame,
            hand: hand.to_string(),
            field,
            got: v.len(),
            expected: N,
        })
    }
    let mut eval = UncertaintyEval::new(criteria);
    for row in rows {
        let Some(gt) = &row.ground_truth else { continue };
        for est in &row.hands {
            let Some(segments) = &est.segments else { continue };
            let Some(t) = gt.hands.iter().find(|t| t.side == est.side) else {
                continue;
            };
            let (estimate, truth) = (
                format!("{} hand", est.side.name()),
                format!("true {} hand", t.side.name()),
            );
            let f = row.frame;
            let kp = sized(f, &estimate, "keypoints", &est.keypoints)?;
            let tkp = sized(f, &truth, "keypoints", &t.keypoints)?;
            let mut verdict = super::hand_uncertainty(est.side, sized(f, &estimate, "segments", segments)?);
            if let Some(k) = &est.uncertain_keypoints {
                verdict.uncertain_keypoints = sized(f, &estimate, "uncertain_keypoints", k)?;
            }
            verdict.wrong_observations = est
                .wrong_observations
                .as_ref()
                .map(|w| sized(f, &estimate, "wrong_observations", w))
                .transpose()?;
            let segment_visible = t
                .segment_visible
                .as_ref()
                .map(|v| sized(f, &truth, "segment_visible", v))
                .transpose()?;
            let truth = HandTruth {
                side: t.side,
                pose: None,
                keypoints: tkp,
                segment_visible,
            };
            eval.add(&verdict, &kp, &truth);
        }
    }
    Ok((eval.hand_frames > 0).then_some(eval))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sharpy_core::Side;
    use sharpy_messages::SegmentUncertainty;
    use sharpy_messages::results::{GroundTruthRow, HandRow};

    /// A hand of `side` half a metre away, with `segments` verdicts when given.
    fn hand(side: Side, segments: Option<usize>) -> HandRow {
        let at = HandTruth {
            side,
            pose: None,
            keypoints: [[0.0, 0.0, 0.5]; NUM_KEYPOINTS],
            segment_visible: None,
        };
        HandRow {
            segments: segments.map(|n| vec![SegmentUncertainty::default(); n]),
            ..HandRow::from_truth(&at)
        }
    }

    fn row(frame: u64, estimate: HandRow) -> Row {
        Row {
            frame,
            timestamp_ns: 0,
            hands: vec![estimate],
            ground_truth: Some(GroundTruthRow {
                hands: vec![hand(Side::Right, None)],
            }),
        }
    }

    #[test]
    fn rows_with_verdicts_and_truth_are_scored() {
        let rows = [
            row(0, hand(Side::Right, Some(NUM_LABELS))),
            row(1, hand(Side::Right, None)),
        ];
        let eval = evaluate_rows(&rows, TruthCriteria::default()).expect("valid rows");
        assert_eq!(eval.map(|e| e.hand_frames), Some(1));
        // A hand of the other side has no truth to be held against.
        let rows = [row(0, hand(Side::Left, Some(NUM_LABELS)))];
        assert!(
            evaluate_rows(&rows, TruthCriteria::default())
                .expect("valid rows")
                .is_none()
        );
    }

    #[test]
    fn a_list_of_the_wrong_length_names_its_frame_hand_and_field() {
        let rows = [row(7, hand(Side::Right, Some(3)))];
        let e = evaluate_rows(&rows, TruthCriteria::default()).expect_err("3 segments");
        assert_eq!(
            e.to_string(),
            "frame 7, right hand: `segments` has 3 entries, expected 20"
        );
    }
}
