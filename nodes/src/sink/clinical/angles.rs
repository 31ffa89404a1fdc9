//! The clinical sink's rows: per frame, hand, finger and measure, the angle of the fitted hand, its
//! validity after the 3-frame uncertainty filter, the same angle of the ground truth and, where the
//! truth knows what is visible, the verdict of the ideal filter.
//!
//! CSV in long (tidy) form, one measurement per line:
//! `frame,timestamp_ns,side,finger,measure,degrees,valid,truth_degrees,ideal_valid` (the last two
//! empty when unknown).

use sharpy_hand::NUM_KEYPOINTS;
use sharpy_messages::{HandState, Side, TrackStatus};
use sharpy_tracking::clinical::{Measure, ValidityFilter, dependent_segments, finger_name, measures};

/// The CSV header line.
pub const CSV_HEADER: &str = "frame,timestamp_ns,side,finger,measure,degrees,valid,truth_degrees,ideal_valid";

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Frame index.
    pub frame: u64,
    /// Capture time (ns).
    pub timestamp_ns: u64,
    /// Hand side.
    pub side: Side,
    /// Finger (0 thumb … 4 pinky).
    pub finger: usize,
    /// What is measured.
    pub measure: Measure,
    /// The estimate's angle (degrees).
    pub degrees: f64,
    /// Kept by the filter.
    pub valid: bool,
    /// The ground truth's angle, computed the same way, when known.
    pub truth: Option<f64>,
    /// Kept by the ideal filter (the same window rule over the truly hidden segments: true
    /// visible fraction below τ_v), when the truth knows what is visible.
    pub ideal_valid: Option<bool>,
}

impl Row {
    /// The row as a CSV line (no newline).
    pub fn csv(&self) -> String {
        let truth = self.truth.map(|t| format!("{t:.4}")).unwrap_or_default();
        let ideal = self.ideal_valid.map(|v| v.to_string()).unwrap_or_default();
        format!(
            "{},{},{},{},{},{:.4},{},{},{}",
            self.frame,
            self.timestamp_ns,
            self.side.name(),
            finger_name(self.finger),
            self.measure.name(),
            self.degrees,
            self.valid,
            truth,
            ideal
        )
    }
}

/// The rows of one fitted hand. `filter` (and `ideal`, the ideal filter, when the truth knows
/// what is visible) has already been advanced with this frame's verdict. A hand whose fit was
/// marked lost gives invalid rows for both. Undefined angles (degenerate keypoints) are left out.
pub fn hand_rows(
    frame: u64,
    timestamp_ns: u64,
    state: &HandState,
    truth: Option<&[[f64; 3]; NUM_KEYPOINTS]>,
    filter: &ValidityFilter,
    ideal: Option<&ValidityFilter>,
) -> Vec<Row> {
    let truth_measures = truth.map(|kp| measures(kp, state.side));
    let lost = state.status == TrackStatus::Lost;
    measures(&state.keypoints, state.side)
        .into_iter()
        .filter_map(|(finger, measure, deg)| {
            let degrees = deg?;
            let truth = truth_measures.as_ref().and_then(|tm| {
                tm.iter()
                    .find(|(f, m, _)| *f == finger && *m == measure)
                    .and_then(|t| t.2)
            });
            let segments = dependent_segments(finger, measure);
            let valid = !lost && filter.valid(&segments);
            let ideal_valid = ideal.map(|f| !lost && f.valid(&segments));
            Some(Row {
                frame,
                timestamp_ns,
                side: state.side,
                finger,
                measure,
                degrees,
                valid,
                truth,
                ideal_valid,
            })
        })
        .collect()
}
