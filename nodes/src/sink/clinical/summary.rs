//! The clinical sink's sequence summary (paper §6.1): per hand, finger and measure, the mean and
//! variance of the angle over all measurements and over those the uncertainty filter kept.
//!
//! Written as `clinical_summary.csv` and printed as the run summary. Variances are sample
//! variances (n − 1) in degrees²; `mae` is the mean |estimate − truth| when ground truth exists.
//! Where the truth also knows what is visible, the filter is compared with the ideal filter (the
//! same window rule over the truly hidden segments): `rms_valid` and `rms_ideal` are the RMS
//! errors of the measurements each keeps, `n_ideal` how many the ideal one keeps, and
//! `ideal_target` whether ours stays within 1.5× + 0.5° of its RMS error keeping ≥ 80 % as many.

use super::angles::Row;
use sharpy_messages::Side;
use sharpy_tracking::clinical::{AngleStats, Measure, finger_name};
use std::collections::BTreeMap;

/// Statistics per (side, finger, measure).
#[derive(Clone, Debug, Default)]
pub struct Summary {
    stats: BTreeMap<(Side, usize, Measure), AngleStats>,
}

/// The CSV header of the summary file.
pub const SUMMARY_HEADER: &str = "side,finger,measure,n,mean,variance,n_valid,mean_valid,variance_valid,kept,mae,mae_valid,rms_valid,n_ideal,rms_ideal,ideal_target";

fn opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.4}")).unwrap_or_default()
}

impl Summary {
    /// Adds one measurement.
    pub fn add(&mut self, row: &Row) {
        self.stats
            .entry((row.side, row.finger, row.measure))
            .or_default()
            .add(row.degrees, row.valid, row.truth);
        if let (Some(true), Some(truth)) = (row.ideal_valid, row.truth) {
            self.stats
                .entry((row.side, row.finger, row.measure))
                .or_default()
                .add_ideal(row.degrees, truth);
        }
    }

    /// Angles the filter target against the ideal filter applies to, and of those, the ones met.
    pub fn ideal_target(&self) -> (usize, usize) {
        let judged: Vec<bool> = self
            .stats
            .values()
            .filter_map(|s| s.meets_ideal_target())
            .collect();
        (judged.len(), judged.iter().filter(|&&m| m).count())
    }

    /// The statistics of one angle, if measured.
    pub fn get(&self, side: Side, finger: usize, measure: Measure) -> Option<&AngleStats> {
        self.stats.get(&(side, finger, measure))
    }

    /// Whether nothing was measured.
    pub fn is_empty(&self) -> bool {
        self.stats.is_empty()
    }

    /// The summary as CSV (header + one line per angle).
    pub fn csv(&self) -> String {
        let mut s = format!("{SUMMARY_HEADER}\n");
        for (&(side, f, m), st) in &self.stats {
            let mae = |mo: &sharpy_tracking::clinical::Moments| (mo.n > 0).then_some(mo.mean);
            s += &format!(
                "{},{},{},{},{:.4},{},{},{},{},{:.4},{},{},{},{},{},{}\n",
                side.name(),
                finger_name(f),
                m.name(),
                st.all.n,
                st.all.mean,
                opt(st.all.variance()),
                st.valid.n,
                opt((st.valid.n > 0).then_some(st.valid.mean)),
                opt(st.valid.variance()),
                st.kept(),
                opt(mae(&st.abs_error_all)),
                opt(mae(&st.abs_error_valid)),
                opt(st.rms_valid()),
                st.sq_error_ideal.n,
                opt(st.rms_ideal()),
                st.meets_ideal_target().map(|m| m.to_string()).unwrap_or_default(),
            );
        }
        s
    }

    /// A short printable table: abduction and MCP flexion per finger (the paper's comparison).
    pub fn text(&self) -> String {
        let mut s = String::from(
            "clinical angles (deg): variance all → filtered, kept frames, mean |error| vs truth; RMS error of ours vs the ideal filter's (kept measurements)\n  side  finger  measure        var_all  var_valid   kept    mae   rms ours / ideal (kept ours / ideal)\n",
        );
        for (&(side, f, m), st) in &self.stats {
            if !matches!(m, Measure::Abduction | Measure::McpFlexion) {
                continue;
            }
            let v = |x: Option<f64>| x.map_or("     -".into(), |v| format!("{v:9.2}"));
            s += &format!(
                "  {:<5} {:<7} {:<12} {} {} {:5.1} % {}{}\n",
                side.name(),
                finger_name(f),
                m.name(),
                v(st.all.variance()),
                v(st.valid.variance()),
                100.0 * st.kept(),
                if st.abs_error_all.n > 0 {
                    format!("{:6.2}", st.abs_error_all.mean)
                } else {
                    String::new()
                },
                match (st.rms_valid(), st.rms_ideal()) {
                    (r, Some(i)) => format!(
                        "  {} / {i:5.2} ({} / {}){}",
                        r.map_or("    -".into(), |r| format!("{r:5.2}")),
                        st.sq_error_valid.n,
                        st.sq_error_ideal.n,
                        if st.meets_ideal_target() == Some(true) {
                            ""
                        } else {
                            "  ✗"
                        }
                    ),
                    _ => String::new(),
                }
            );
        }
        let (judged, met) = self.ideal_target();
        if judged > 0 {
            s += &format!(
                "  filter vs ideal (RMS ≤ 1.5× + 0.5°, ≥ 80 % as many kept): {met} of {judged} angles (all measures) met\n"
            );
        }
        s.trim_end().to_string()
    }
}
