//! The `detector_calibration` sink: measures how far a learned detector's F lies from the truth on
//! synthetic frames and writes the model's calibration (its ε_2d) for the uncertainty test.
//!
//! Per detection, frame and predicted segment (the pixels whose label d(F) is that segment), each
//! pixel on the true hand gives the L1 error Σ_c |F_c − F_gt,c| against the ground-truth
//! correspondence image; pixels off the true hand count in the segment's size only, as pixels
//! outside the rendered fit do in the uncertainty test (true where nothing covers the hand, as in
//! the calibration graph's scenes: an occluder's pixels would lie inside an exact fit's render and
//! be compared there). Segments that are truly visible (true
//! visible fraction ≥ τ_v) and have at least `min_pixels` pixels are judged; ε_2d is the smallest
//! threshold under which a fraction `coverage` of them would pass the 2D test had the fit been
//! exact ([`choose_eps_2d`]). Frames without ground truth are skipped.

use sharpy_detection::calibration::{Calibration, Measurement, choose_eps_2d, segment_statistic};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::segments::NUM_LABELS;
use sharpy_messages::{Frame, Labelled, LabelledHand};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::uncertainty::eval::TruthCriteria;
use sharpy_tracking::uncertainty::{UncertaintyConfig, l1_error};
use std::path::PathBuf;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const LABELLED: Port<Labelled> = Port::new("labelled");

/// Registers `detector_calibration`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `detector_calibration` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "detector_calibration",
        "Calibrates a learned detector on frames with ground truth: its F error per segment → the model's ε_2d, written as NAME.calibration.json for the network node",
        build,
    )
    .input(LABELLED.required("the detector's hands with their labels d(F) (from correspond)"))
    .input(FRAME.required("frames with ground truth (hand index and correspondence image)"))
    .params(CalibrationConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `detector_calibration` node's parameters.
    pub struct CalibrationConfig {
        /// calibration file in the output folder (copy it beside the model as NAME.calibration.json)
        file: String = "detector.calibration.json".to_string() => text(),
        /// fraction of truly visible, exactly placed segments that must pass the 2D test
        coverage: f64 = 0.95 => float(0.5, 1.0, ""),
        /// τ_2d the threshold is chosen for (the uncertainty node refuses a calibration for another τ_2d than its own)
        tau_2d: f64 = UncertaintyConfig::default().tau_2d => float(0.01, 1.0, ""),
        /// a segment is judged only when its true visible fraction reaches this (the truth's τ_v)
        tau_v: f64 = TruthCriteria::default().visible => float(0.0, 1.0, ""),
        /// segments with fewer predicted pixels in a frame are not judged
        min_pixels: usize = 30 => count(1, 100_000, "px"),
    }
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = CalibrationConfig::from_params(p)?;
    if c.file.trim().is_empty() {
        return Err(BuildError::param("file", "the calibration needs a file name"));
    }
    Ok(Box::new(DetectorCalibration {
        path: ctx.out_path(&c.file),
        cfg: c,
        model: None,
        statistics: Vec::new(),
        errors: Vec::new(),
        frames: 0,
        result: None,
    }))
}

struct DetectorCalibration {
    cfg: CalibrationConfig,
    path: PathBuf,
    /// The model's name and CRC-32, from the first detection; every later one must agree.
    model: Option<(String, u32)>,
    /// One [`segment_statistic`] per judged segment and frame.
    statistics: Vec<f64>,
    /// Every measured pixel error, for the percentiles.
    errors: Vec<f32>,
    frames: u64,
    result: Option<Calibration>,
}

impl DetectorCalibration {
    fn add_hand(&mut self, frame: &Frame, hand: &LabelledHand) -> Result<(), NodeError> {
        let det = &hand.detection;
        let info = det.detector.as_ref().ok_or_else(|| {
            NodeError::new(
                "the detections carry no model: calibrate a learned detector (a `network` node), not the oracle",
            )
        })?;
        match &self.model {
            None => self.model = Some((info.model.clone(), info.model_crc32)),
            Some((name, crc)) if *crc != info.model_crc32 => {
                return Err(NodeError::new(format!(
                    "detections of two models ({name} and {}); calibrate one model at a time",
                    info.model
                )));
            }
            Some(_) => {}
        }
        let Some(gt) = &frame.ground_truth else {
            return Ok(());
        };
        let (Some(index), Some(truth_f)) = (&gt.hand_index, &gt.correspondence) else {
            return Ok(());
        };
        // The true hand is the one this detection covers most.
        let b = det.bbox;
        let mut votes = vec![0usize; gt.hands.len() + 1];
        for (x, y, &m) in det.mask.pixels() {
            if let Some(v) = index
                .get(b.x0 + x, b.y0 + y)
                .filter(|_| m > 0)
                .and_then(|&k| votes.get_mut(k as usize))
            {
                *v += 1;
            }
        }
        let Some((k, _)) = votes
            .iter()
            .enumerate()
            .skip(1)
            .max_by_key(|(_, v)| **v)
            .filter(|(_, v)| **v > 0)
        else {
            return Ok(());
        };
        let truth = &gt.hands[k - 1];
        let mut size = [0usize; NUM_LABELS];
        let mut errors: Vec<Vec<f64>> = vec![Vec::new(); NUM_LABELS];
        for (x, y, &l) in hand.labels.pixels() {
            let l = l as usize;
            if l >= NUM_LABELS {
                continue;
            }
            size[l] += 1;
            let (fx, fy) = (b.x0 + x, b.y0 + y);
            if index.get(fx, fy) != Some(&(k as u8)) {
                continue;
            }
            let (Some(f), Some(t)) = (det.correspondence.get(x, y), truth_f.get(fx, fy)) else {
                continue;
            };
            let l1 = l1_error(f, t);
            errors[l].push(l1);
            self.errors.push(l1 as f32);
        }
        let tau_v = self.cfg.tau_v;
        for (l, e) in errors.iter_mut().enumerate() {
            let visible = truth
                .segment_visible
                .as_ref()
                .and_then(|v| v.get(l))
                .is_some_and(|&v| v as f64 >= tau_v);
            if visible && size[l] >= self.cfg.min_pixels {
                self.statistics
                    .push(segment_statistic(e, size[l], self.cfg.tau_2d));
            }
        }
        Ok(())
    }
}

impl Node for DetectorCalibration {
    fn process(&mut self, _: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let labelled = inputs.require(LABELLED)?;
        if frame.ground_truth.is_some() {
            self.frames += 1;
        }
        for hand in &labelled.hands {
            self.add_hand(frame, hand)?;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        let Some((model, crc)) = self.model.clone() else {
            return Err(NodeError::new(format!(
                "{} frames with ground truth, but no detection of a learned model in them: nothing to calibrate on",
                self.frames
            )));
        };
        let segments = self.statistics.len() as u64;
        let eps = choose_eps_2d(&mut self.statistics, self.cfg.coverage).ok_or_else(|| {
            NodeError::new(format!(
                "{} frames gave no truly visible segment of at least {} px: nothing to calibrate on",
                self.frames, self.cfg.min_pixels
            ))
        })?;
        self.errors.sort_unstable_by(f32::total_cmp);
        let pct = |q: f64| {
            let i = ((q * self.errors.len() as f64) as usize).min(self.errors.len().saturating_sub(1));
            self.errors.get(i).map_or(0.0, |&e| e as f64)
        };
        let calibration = Calibration {
            model,
            model_crc32: crc,
            eps_2d: eps.max(1e-6),
            measurement: Measurement {
                frames: self.frames,
                segments,
                pixels: self.errors.len() as u64,
                tau_2d: self.cfg.tau_2d,
                coverage: self.cfg.coverage,
                min_pixels: self.cfg.min_pixels,
                pixel_l1_p50_p90_p99: [pct(0.5), pct(0.9), pct(0.99)],
            },
        };
        let json = serde_json::to_string_pretty(&calibration)
            .map_err(|e| NodeError::with_context("calibration", e))?;
        std::fs::write(&self.path, json + "\n")
            .map_err(|e| NodeError::with_context(self.path.display(), e))?;
        self.result = Some(calibration);
        Ok(())
    }

    fn summary(&self) -> Option<String> {
        let c = self.result.as_ref()?;
        let m = &c.measurement;
        Some(format!(
            "{}: eps_2d {:.4} ({:.0} % of {} truly visible segments pass at tau_2d {}; pixel L1 error p50 {:.3}, p90 {:.3}, p99 {:.3} over {} pixels, {} frames) → {}",
            c.model,
            c.eps_2d,
            100.0 * m.coverage,
            m.segments,
            m.tau_2d,
            m.pixel_l1_p50_p90_p99[0],
            m.pixel_l1_p50_p90_p99[1],
            m.pixel_l1_p50_p90_p99[2],
            m.pixels,
            m.frames,
            self.path.display()
        ))
    }
}
