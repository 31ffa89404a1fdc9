//! Accuracy against ground truth, as the paper's Results table reports it (MEPE, 3D PCK@15/30 mm,
//! per hand side) plus AUC 0–50 mm, shape error and failure rate: the `metrics` sink and `sharpy eval`.
//!
//! Definitions (all keypoints are the 21 of manopth order, absolute camera space, no alignment):
//! - error of a keypoint = ‖estimate − truth‖ in mm;
//! - MEPE = mean error over every keypoint of every hand that has a usable estimate (same side,
//!   all 21 keypoints finite); hands without one are counted as `missed` and left out of MEPE;
//! - PCK@t = fraction of keypoints with error ≤ t over every ground-truth hand, a missed hand's 21
//!   keypoints counting as wrong (so missing a hand cannot improve PCK);
//! - AUC = (1/50)∫₀⁵⁰ PCK(t) dt, computed exactly as the mean of max(0, 1 − e/50) (missed: 0);
//! - shape error = mean vertex distance (mm) between the rest-pose mesh v_template + shapedirs·β with
//!   the estimated β and with the true β, averaged over matched frames (and its last value);
//! - failure rate = among a side's estimated frames after its first, the fraction whose status is
//!   `initialized` or `lost` (re-initialised, or about to be);
//! - false hands = estimates of a side in frames whose ground truth has no hand of that side (a
//!   detector's phantom hand), counted per side and as frames with at least one.
//!
//! Estimates are matched to ground truth by side (the first estimate of that side).

use serde::Serialize;
use sharpy_hand::npz::{is_builtin, load_hand_pair};
use sharpy_hand::{HandModel, NUM_BETAS, NUM_KEYPOINTS, Side};
use sharpy_messages::TrackStatus;
use sharpy_messages::results::{HandRow, Row};
use std::collections::BTreeMap;
use std::io::BufRead;
use thiserror::Error;

/// PCK thresholds of the paper's table (mm).
pub const PCK_THRESHOLDS_MM: [f64; 2] = [15.0, 30.0];
/// Upper end of the AUC range (mm).
pub const AUC_MAX_MM: f64 = 50.0;

/// A ground-truth hand of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthSample {
    /// Left or right.
    pub side: Side,
    /// The 21 keypoints (m, camera frame, manopth order).
    pub keypoints: [[f64; 3]; NUM_KEYPOINTS],
    /// True shape β (empty when unknown: no shape error then).
    pub betas: Vec<f64>,
}

/// An estimated hand of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimateSample {
    /// Left or right.
    pub side: Side,
    /// How the estimate came about.
    pub status: TrackStatus,
    /// The 21 keypoints (m, camera frame, manopth order).
    pub keypoints: [[f64; 3]; NUM_KEYPOINTS],
    /// Estimated shape β.
    pub betas: Vec<f64>,
}

/// Why metrics cannot be computed.
#[derive(Debug, Error)]
pub enum MetricsError {
    /// A line of a results file is not a valid row.
    #[error("line {line}: {source}")]
    Row {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        #[source]
        source: RowError,
    },
    /// Reading the results failed.
    #[error("reading results: {0}")]
    Io(#[from] std::io::Error),
    /// A shape model has an unusable `shapedirs`.
    #[error("{side} model: shapedirs has {got} values, expected {expected}")]
    Model {
        /// Which model.
        side: &'static str,
        /// Values present.
        got: usize,
        /// Values expected (V·3·10).
        expected: usize,
    },
}

/// What is wrong with one row of a results file.
#[derive(Debug, Error)]
pub enum RowError {
    /// The line is not JSON of the row format.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The row parses but one of its hands cannot be evaluated.
    #[error("frame {frame}: {source}")]
    Frame {
        /// The row's frame index.
        frame: u64,
        /// What is wrong with the hand.
        #[source]
        source: SampleError,
    },
}

/// Why a row's hand cannot become a sample ([`samples`]).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SampleError {
    /// An estimated hand without 21 keypoints.
    #[error("{} hand has {got} keypoints, expected 21", side.name())]
    Keypoints {
        /// The hand's side.
        side: Side,
        /// Keypoints present.
        got: usize,
    },
    /// A ground-truth hand without 21 keypoints.
    #[error("ground truth: {} hand has {got} keypoints, expected 21", side.name())]
    TruthKeypoints {
        /// The hand's side.
        side: Side,
        /// Keypoints present.
        got: usize,
    },
}

/// The rest meshes behind the shape error: v_template and shapedirs per side.
#[derive(Clone, Debug)]
pub struct ShapeModels {
    models: BTreeMap<Side, (Vec<[f64; 3]>, Vec<f64>)>,
}

impl ShapeModels {
    /// From one model per side (a side may be missing: no shape error for it).
    pub fn new(models: &[&HandModel]) -> Result<Self, MetricsError> {
        let mut out = BTreeMap::new();
        for m in models {
            let expected = m.v_template.len() * 3 * NUM_BETAS;
            if m.shapedirs.len() != expected {
                return Err(MetricsError::Model {
                    side: m.side.name(),
                    got: m.shapedirs.len(),
                    expected,
                });
            }
            out.insert(m.side, (m.v_template.clone(), m.shapedirs.clone()));
        }
        Ok(ShapeModels { models: out })
    }

    /// Mean distance (mm) between the rest meshes shaped with `a` and with `b`; `None` without a
    /// model for `side` or when a β is not 10 finite values.
    pub fn shape_error_mm(&self, side: Side, a: &[f64], b: &[f64]) -> Option<f64> {
        let (template, dirs) = self.models.get(&side)?;
        let ok = |x: &[f64]| x.len() == NUM_BETAS && x.iter().all(|v| v.is_finite());
        if !ok(a) || !ok(b) || template.is_empty() {
            return None;
        }
        let diff: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        // The template cancels: only shapedirs·(β_a − β_b) remains.
        let mut sum = 0.0;
        for v in 0..template.len() {
            let mut d2 = 0.0;
            for axis in 0..3 {
                let row = &dirs[(v * 3 + axis) * NUM_BETAS..(v * 3 + axis + 1) * NUM_BETAS];
                let d: f64 = row.iter().zip(&diff).map(|(s, x)| s * x).sum();
                d2 += d * d;
            }
            sum += d2.sqrt();
        }
        Some(1000.0 * sum / template.len() as f64)
    }
}

/// Running totals of one side.
#[derive(Clone, Debug, Default)]
struct SideAccum {
    truth_hands: u64,
    missed: u64,
    /// Per-keypoint errors (mm) of matched hands.
    errors: Vec<f64>,
    per_keypoint: [f64; NUM_KEYPOINTS],
    shape: Vec<f64>,
    estimated: u64,
    reinit_after_first: u64,
    false_hands: u64,
}

/// Accumulates frames and computes the report.
#[derive(Clone, Debug, Default)]
pub struct Evaluator {
    shape: Option<ShapeModels>,
    sides: BTreeMap<Side, SideAccum>,
    frames: u64,
    false_hand_frames: u64,
}

impl Evaluator {
    /// An evaluator; with `shape` models it also reports the shape error.
    pub fn new(shape: Option<ShapeModels>) -> Self {
        Evaluator {
            shape,
            ..Default::default()
        }
    }

    /// Adds one frame: its ground-truth hands and the tracker's estimates.
    pub fn add_frame(&mut self, truth: &[TruthSample], estimates: &[EstimateSample]) {
        self.frames += 1;
        let mut phantom = false;
        for e in estimates {
            let acc = self.sides.entry(e.side).or_default();
            if acc.estimated > 0 && matches!(e.status, TrackStatus::Initialized | TrackStatus::Lost) {
                acc.reinit_after_first += 1;
            }
            acc.estimated += 1;
            if !truth.iter().any(|t| t.side == e.side) {
                acc.false_hands += 1;
                phantom = true;
            }
        }
        self.false_hand_frames += phantom as u64;
        for t in truth {
            let acc = self.sides.entry(t.side).or_default();
            acc.truth_hands += 1;
            let est = estimates
                .iter()
                .find(|e| e.side == t.side)
                .filter(|e| e.keypoints.iter().flatten().all(|x| x.is_finite()));
            let Some(e) = est else {
                acc.missed += 1;
                continue;
            };
            for (k, (a, b)) in e.keypoints.iter().zip(&t.keypoints).enumerate() {
                let err =
                    1000.0 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
                acc.errors.push(err);
                acc.per_keypoint[k] += err;
            }
            if let Some(s) = self
                .shape
                .as_ref()
                .and_then(|m| m.shape_error_mm(t.side, &e.betas, &t.betas))
            {
                acc.shape.push(s);
            }
        }
    }

    /// Frames added so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The metrics per side and over both sides.
    pub fn report(&self) -> MetricsReport {
        let sides: Vec<SideReport> = self
            .sides
            .iter()
            .map(|(side, acc)| side_report(side.name(), std::slice::from_ref(acc)))
            .collect();
        let all: Vec<SideAccum> = self.sides.values().cloned().collect();
        MetricsReport {
            frames: self.frames,
            false_hand_frames: self.false_hand_frames,
            sides,
            all: side_report("all", &all),
        }
    }
}

/// The metrics of one side (or of all hands).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SideReport {
    /// "left", "right" or "all".
    pub side: String,
    /// Ground-truth hands seen.
    pub truth_hands: u64,
    /// Ground-truth hands without a usable estimate of their side.
    pub missed: u64,
    /// Keypoints in MEPE (21 per matched hand).
    pub keypoints: u64,
    /// Mean end-point error (mm); `None` when nothing was matched.
    pub mepe_mm: Option<f64>,
    /// 3D PCK at 15 mm, percent of all ground-truth keypoints.
    pub pck15_pct: Option<f64>,
    /// 3D PCK at 30 mm, percent.
    pub pck30_pct: Option<f64>,
    /// Area under the PCK curve over 0–50 mm, in [0, 1].
    pub auc_0_50: Option<f64>,
    /// Mean shape error over matched frames (mm).
    pub shape_error_mm: Option<f64>,
    /// Shape error of the last matched frame (mm): where β converged to.
    pub shape_error_final_mm: Option<f64>,
    /// Estimated frames (hands) of this side.
    pub estimated: u64,
    /// Estimated frames after the first whose status was `initialized` or `lost`.
    pub reinitialised: u64,
    /// `reinitialised` / (`estimated` − 1·sides), in [0, 1].
    pub failure_rate: Option<f64>,
    /// Estimates of this side in frames whose ground truth has no hand of this side.
    pub false_hands: u64,
    /// MEPE per keypoint (mm, manopth order).
    pub per_keypoint_mepe_mm: Vec<f64>,
}

/// The full report: per side and over all hands.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MetricsReport {
    /// Frames evaluated.
    pub frames: u64,
    /// Frames with at least one false hand (an estimated side the ground truth does not have).
    pub false_hand_frames: u64,
    /// One entry per side seen, left first.
    pub sides: Vec<SideReport>,
    /// Over all hands.
    pub all: SideReport,
}

fn side_report(name: &str, accs: &[SideAccum]) -> SideReport {
    let errors: Vec<f64> = accs.iter().flat_map(|a| a.errors.iter().copied()).collect();
    let truth_hands: u64 = accs.iter().map(|a| a.truth_hands).sum();
    let missed: u64 = accs.iter().map(|a| a.missed).sum();
    let matched: u64 = truth_hands - missed;
    let total_kp = truth_hands * NUM_KEYPOINTS as u64;
    let frac = |n: usize| (total_kp > 0).then(|| 100.0 * n as f64 / total_kp as f64);
    let pck = |t: f64| frac(errors.iter().filter(|&&e| e <= t).count());
    let auc = (total_kp > 0).then(|| {
        errors
            .iter()
            .map(|e| (1.0 - e / AUC_MAX_MM).max(0.0))
            .sum::<f64>()
            / total_kp as f64
    });
    let shape: Vec<f64> = accs.iter().flat_map(|a| a.shape.iter().copied()).collect();
    let estimated: u64 = accs.iter().map(|a| a.estimated).sum();
    let reinitialised: u64 = accs.iter().map(|a| a.reinit_after_first).sum();
    let firsts = accs.iter().filter(|a| a.estimated > 0).count() as u64;
    let per_keypoint_mepe_mm = if matched > 0 {
        (0..NUM_KEYPOINTS)
            .map(|k| accs.iter().map(|a| a.per_keypoint[k]).sum::<f64>() / matched as f64)
            .collect()
    } else {
        Vec::new()
    };
    SideReport {
        side: name.to_string(),
        truth_hands,
        missed,
        keypoints: errors.len() as u64,
        mepe_mm: mean(&errors),
        pck15_pct: pck(PCK_THRESHOLDS_MM[0]),
        pck30_pct: pck(PCK_THRESHOLDS_MM[1]),
        auc_0_50: auc,
        shape_error_mm: mean(&shape),
        shape_error_final_mm: if accs.len() == 1 {
            shape.last().copied()
        } else {
            None
        },
        estimated,
        reinitialised,
        failure_rate: (estimated > firsts).then(|| reinitialised as f64 / (estimated - firsts) as f64),
        false_hands: accs.iter().map(|a| a.false_hands).sum(),
        per_keypoint_mepe_mm,
    }
}

fn mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

impl MetricsReport {
    /// The table printed at the end of a run and by `sharpy eval`.
    pub fn table(&self) -> String {
        let opt = |x: Option<f64>, prec: usize| x.map_or("-".to_string(), |v| format!("{v:.prec$}"));
        let mut s = format!(
            "accuracy over {} frames (21 keypoints, absolute camera space)\n{:<6} {:>6} {:>6} {:>6} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}\n",
            self.frames,
            "hand",
            "hands",
            "missed",
            "false",
            "MEPE mm",
            "PCK@15 %",
            "PCK@30 %",
            "AUC0-50",
            "shape mm",
            "final mm",
            "fail %"
        );
        for r in self
            .sides
            .iter()
            .chain((self.sides.len() > 1).then_some(&self.all))
        {
            s += &format!(
                "{:<6} {:>6} {:>6} {:>6} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}\n",
                r.side,
                r.truth_hands,
                r.missed,
                r.false_hands,
                opt(r.mepe_mm, 2),
                opt(r.pck15_pct, 2),
                opt(r.pck30_pct, 2),
                opt(r.auc_0_50, 3),
                opt(r.shape_error_mm, 2),
                opt(r.shape_error_final_mm, 2),
                opt(r.failure_rate.map(|f| 100.0 * f), 1),
            );
        }
        if self.false_hand_frames > 0 {
            s += &format!(
                "false hands (an estimated side the frame does not have) in {} of {} frames\n",
                self.false_hand_frames, self.frames
            );
        }
        s.trim_end().to_string()
    }
}

/// The hand's 21 keypoints, or how many it has.
fn keypoints(h: &HandRow) -> Result<[[f64; 3]; NUM_KEYPOINTS], usize> {
    h.keypoints.as_slice().try_into().map_err(|_| h.keypoints.len())
}

/// The ground-truth hands and the estimates of one frame.
pub type FrameSamples = (Vec<TruthSample>, Vec<EstimateSample>);

/// A results row's ground truth and estimates as samples (`None` without ground truth); an
/// estimate without a status counts as tracked.
pub fn samples(row: &Row) -> Result<Option<FrameSamples>, SampleError> {
    let Some(gt) = &row.ground_truth else {
        return Ok(None);
    };
    let truth = gt
        .hands
        .iter()
        .map(|h| {
            Ok(TruthSample {
                side: h.side,
                keypoints: keypoints(h).map_err(|got| SampleError::TruthKeypoints { side: h.side, got })?,
                betas: h.betas.clone(),
            })
        })
        .collect::<Result<Vec<_>, SampleError>>()?;
    let est = row
        .hands
        .iter()
        .map(|h| {
            Ok(EstimateSample {
                side: h.side,
                status: h.status.unwrap_or(TrackStatus::Tracking),
                keypoints: keypoints(h).map_err(|got| SampleError::Keypoints { side: h.side, got })?,
                betas: h.betas.clone(),
            })
        })
        .collect::<Result<Vec<_>, SampleError>>()?;
    Ok(Some((truth, est)))
}

/// Recomputes the report from a results file (one JSON row per line; blank lines are skipped, rows
/// without ground truth are not evaluated).
pub fn evaluate_jsonl(
    reader: impl BufRead,
    shape: Option<ShapeModels>,
) -> Result<MetricsReport, MetricsError> {
    let mut ev = Evaluator::new(shape);
    for (i, line) in reader.lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let row_err = |source: RowError| MetricsError::Row { line: i + 1, source };
        let row: Row = serde_json::from_str(&line).map_err(|e| row_err(e.into()))?;
        if let Some((truth, est)) = samples(&row).map_err(|source| {
            row_err(RowError::Frame {
                frame: row.frame,
                source,
            })
        })? {
            ev.add_frame(&truth, &est);
        }
    }
    Ok(ev.report())
}

/// Why a results file cannot be evaluated; names the file or the model.
#[derive(Debug, Error)]
pub enum EvalError {
    /// The file cannot be opened or a row is invalid.
    #[error("{path}: {source}")]
    Results {
        /// The results file.
        path: String,
        /// What went wrong (with the line number for a bad row).
        #[source]
        source: MetricsError,
    },
    /// The shape model cannot be loaded.
    #[error("--model {model}: {source}")]
    Model {
        /// The model argument.
        model: String,
        /// What went wrong (boxed: a model error is large, and rare).
        #[source]
        source: Box<sharpy_hand::ModelError>,
    },
    /// The shape model loads but has no usable shape space.
    #[error("--model {model}: {source}")]
    ShapeModel {
        /// The model argument.
        model: String,
        /// What is wrong with it.
        #[source]
        source: MetricsError,
    },
}

/// `sharpy eval`: recomputes the metrics sink's report from a `jsonl` sink's results file, with
/// the shape error on `model` (`builtin` or a right-hand MANO-format .npz, as the nodes take it;
/// a relative path from the working directory).
pub fn evaluate_file(path: &std::path::Path, model: &str) -> Result<MetricsReport, EvalError> {
    let npz = (!is_builtin(model)).then(|| std::path::Path::new(model));
    let m = load_hand_pair(npz).map_err(|source| EvalError::Model {
        model: model.to_string(),
        source: Box::new(source),
    })?;
    let shape = ShapeModels::new(&[&m.left, &m.right]).map_err(|source| EvalError::ShapeModel {
        model: model.to_string(),
        source,
    })?;
    let results_err = |source| EvalError::Results {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(path).map_err(|e| results_err(e.into()))?;
    evaluate_jsonl(std::io::BufReader::new(file), Some(shape)).map_err(results_err)
}
