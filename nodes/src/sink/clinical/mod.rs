//! The `clinical` sink (paper §6.1): turns each fitted hand into the angles a clinician reads —
//! finger abduction, MCP/PIP/DIP flexion and MCP hyperextension — filtered by the uncertainty stage.
//!
//! Writes next to the run's other outputs: `<prefix>.csv` (long form, one measurement per line,
//! see [`angles`]), `<prefix>_summary.csv` (mean and variance per angle, unfiltered and filtered,
//! see [`summary`]) and `<prefix>_<side>.png` (the figure, see [`plot`]). The angle math and the
//! filter are `sharpy_tracking::clinical`.

pub mod angles;
pub mod plot;
pub mod summary;

use angles::{CSV_HEADER, Row, hand_rows};
use plot::{Panel, Series, write_plot};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_messages::{Frame, HandStates, NUM_LABELS, Side, Uncertainties};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::clinical::{FilterRule, Measure, ValidityFilter, finger_name};
use sharpy_tracking::uncertainty::eval::TruthCriteria;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use summary::Summary;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const STATES: Port<HandStates> = Port::new("states");
const UNCERTAINTY: Port<Uncertainties> = Port::new("uncertainty");

/// Registers the `clinical` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `clinical` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "clinical",
        "Hand-function angles (abduction, MCP/PIP/DIP flexion) per finger, filtered by uncertainty: CSV, summary, plots",
        build,
    )
    .input(FRAME.required("frames (timestamps, ground truth)"))
    .input(STATES.required("fitted hands"))
    .input(UNCERTAINTY.optional(
        "verdicts of the uncertainty stage; unconnected = every measurement valid",
    ))
    .params(ClinicalConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `clinical` node's parameters.
    pub struct ClinicalConfig {
        /// file name prefix in the output folder
        prefix: String = "clinical".to_string() => text(),
        /// discard a measurement when one of its segments was uncertain within this many frames
        window: usize = 3 => count(1, 1000, "frames"),
        /// any_in_window: discard when a segment was uncertain in any of the last `window` frames (the
        /// paper's figure: every flagged pose is a grey dot); all_in_window: only when uncertain in all of them
        filter: FilterRule = FilterRule::default() => choice_of(),
        /// write the PNG figure per hand side
        plots: bool = true => flag(),
        /// first frame analysed (CSV, summary, plots); earlier frames only feed the filter
        first_frame: i64 = 0 => int(0, i64::MAX, "frames"),
        /// the ideal filter (ground truth) counts a segment as hidden below this true visible fraction
        ideal_tau_v: f64 = TruthCriteria::default().visible => float(0.0, 1.0, ""),
        /// last frame analysed; -1 = to the end (e.g. only the phase where the fingers hold still)
        last_frame: i64 = -1 => int(-1, i64::MAX, "frames"),
    }
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = ClinicalConfig::from_params(p)?;
    let prefix = c.prefix.clone();
    if prefix.is_empty() || prefix.contains(['/', '\\']) {
        return Err(BuildError::param(
            "prefix",
            "must be a plain, non-empty file name",
        ));
    }
    Ok(Box::new(Clinical {
        csv_path: ctx.out_path(&format!("{prefix}.csv")),
        summary_path: ctx.out_path(&format!("{prefix}_summary.csv")),
        plot_base: ctx.out_path(&prefix),
        window: c.window,
        rule: c.filter,
        first: c.first_frame.max(0) as u64,
        last: u64::try_from(c.last_frame).ok(),
        plots: c.plots,
        ideal_tau_v: c.ideal_tau_v,
        csv: None,
        filters: BTreeMap::new(),
        ideal_filters: BTreeMap::new(),
        summary: Summary::default(),
        series: BTreeMap::new(),
    }))
}

type SeriesKey = (Side, Measure, usize);

struct Clinical {
    csv_path: PathBuf,
    summary_path: PathBuf,
    plot_base: PathBuf,
    window: usize,
    /// How the window is read (see [`FilterRule`]).
    rule: FilterRule,
    /// Frames analysed: `first..=last` (`None`: to the end).
    first: u64,
    last: Option<u64>,
    plots: bool,
    /// τ_v of the ideal filter.
    ideal_tau_v: f64,
    csv: Option<BufWriter<File>>,
    filters: BTreeMap<Side, ValidityFilter>,
    /// Per side: the ideal filter, fed with the truly hidden segments.
    ideal_filters: BTreeMap<Side, ValidityFilter>,
    summary: Summary,
    /// Per (side, measure, finger): the plotted series.
    series: BTreeMap<SeriesKey, Series>,
}

impl Clinical {
    fn io(&self, e: std::io::Error) -> NodeError {
        NodeError::with_context(format_args!("writing {}", self.csv_path.display()), e)
    }

    fn write_rows(&mut self, rows: &[Row]) -> Result<(), NodeError> {
        if self.csv.is_none() {
            let f = File::create(&self.csv_path).map_err(|e| self.io(e))?;
            let mut w = BufWriter::new(f);
            writeln!(w, "{CSV_HEADER}").map_err(|e| self.io(e))?;
            self.csv = Some(w);
        }
        let mut err = None;
        if let Some(w) = self.csv.as_mut() {
            for r in rows {
                if let Err(e) = writeln!(w, "{}", r.csv()) {
                    err = Some(e);
                    break;
                }
            }
        }
        err.map_or(Ok(()), |e| Err(self.io(e)))
    }
}

impl Node for Clinical {
    fn start(&mut self) -> Result<(), NodeError> {
        // Create the CSV up front so that a run with no hand still leaves a valid (header-only) file.
        self.write_rows(&[])
    }

    fn process(&mut self, ctx: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let (Some(frame), Some(states)) = (inputs.get(FRAME)?, inputs.get(STATES)?) else {
            return Ok(Flow::Continue);
        };
        let unc = inputs.get(UNCERTAINTY)?;
        let mut rows = Vec::new();
        for state in &states.hands {
            let key = state.side;
            let (window, rule) = (self.window, self.rule);
            let filter = self
                .filters
                .entry(key)
                .or_insert_with(|| ValidityFilter::with_rule(window, rule));
            // A verdict message without this hand counts as fully uncertain; no message at all (an
            // unconnected input) as certain.
            let flags = unc.map(|u| {
                u.hands
                    .iter()
                    .find(|h| h.side == state.side)
                    .map_or([true; NUM_LABELS], |h| h.segments.map(|s| s.uncertain()))
            });
            filter.push(flags.as_ref().map(|f| f.as_slice()));
            let truth = frame
                .ground_truth
                .as_ref()
                .and_then(|gt| gt.hands.iter().find(|h| h.side == state.side));
            // The ideal filter: the same rule over what the truth says is hidden.
            let tau_v = self.ideal_tau_v;
            let hidden = truth
                .and_then(|t| t.segment_visible)
                .map(|v| v.map(|f| (f as f64) < tau_v));
            let ideal = hidden.map(|hidden| {
                let f = self
                    .ideal_filters
                    .entry(key)
                    .or_insert_with(|| ValidityFilter::with_rule(window, rule));
                f.push(Some(&hidden));
                &*f
            });
            let filter = &self.filters[&key];
            rows.extend(hand_rows(
                ctx.frame,
                frame.timestamp_ns,
                state,
                truth.map(|h| &h.keypoints),
                filter,
                ideal,
            ));
        }
        // The filter has seen every frame; only the analysed range is written and counted.
        if ctx.frame < self.first || self.last.is_some_and(|l| ctx.frame > l) {
            return Ok(Flow::Continue);
        }
        for r in &rows {
            self.summary.add(r);
            if self.plots {
                self.series
                    .entry((r.side, r.measure, r.finger))
                    .or_default()
                    .push((r.frame, r.degrees, r.valid));
            }
        }
        self.write_rows(&rows)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some(mut w) = self.csv.take() {
            w.flush().map_err(|e| self.io(e))?;
        }
        std::fs::write(&self.summary_path, self.summary.csv()).map_err(|e| {
            NodeError::with_context(format_args!("writing {}", self.summary_path.display()), e)
        })?;
        if !self.plots {
            return Ok(());
        }
        for side in [Side::Left, Side::Right] {
            let key = side;
            let panels: Vec<Panel> = Measure::ALL
                .iter()
                .map(|&m| Panel {
                    title: format!("{} hand: {} (deg)", side.name(), m.name().replace('_', " ")),
                    series: (0..5)
                        .filter_map(|f| {
                            self.series
                                .get(&(key, m, f))
                                .map(|s| (f, finger_name(f).to_string(), s.clone()))
                        })
                        .collect(),
                })
                .collect();
            if panels.iter().all(|p| p.series.is_empty()) {
                continue;
            }
            let path = PathBuf::from(format!("{}_{}.png", self.plot_base.display(), side.name()));
            write_plot(&path, &panels)
                .map_err(|e| NodeError::with_context(format_args!("plot {}", path.display()), e))?;
        }
        Ok(())
    }

    fn summary(&self) -> Option<String> {
        (!self.summary.is_empty()).then(|| self.summary.text())
    }
}
