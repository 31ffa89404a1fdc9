//! The `metrics` sink: accuracy of the tracked hands against the frames' ground truth (MEPE, PCK,
//! AUC, shape error, failure rate; see `sharpy_tracking::metrics`), printed and saved at the end.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_messages::{Frame, HandStates};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::metrics::{EstimateSample, Evaluator, ShapeModels, TruthSample};
use std::path::PathBuf;

use crate::model::{load_models, model_param};

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const STATES: Port<HandStates> = Port::new("states");

/// Registers `metrics`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `metrics` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "metrics",
        "Accuracy against ground truth: MEPE, 3D PCK@15/30 mm, AUC 0–50 mm per side, shape error, failure rate; table at the end, JSON file",
        build,
    )
    .input(FRAME.required("frames with ground truth (frames without are skipped)"))
    .input(STATES.optional("the tracker's estimates (nothing = no hand estimated)"))
    .params(MetricsConfig::specs())
    .param(model_param())
}

sharpy_runtime::node_config! {
    /// The `metrics` node's parameters (and the shared `model`).
    pub struct MetricsConfig {
        /// report file in the output folder; empty = none
        file: String = "metrics.json".to_string() => text(),
    }
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let m = load_models(ctx, p.str("model")?)?;
    let shape = ShapeModels::new(&[&m.left, &m.right]).map_err(|e| BuildError::param_error("model", e))?;
    let file = MetricsConfig::from_params(p)?.file;
    let file = file.as_str();
    Ok(Box::new(Metrics {
        eval: Evaluator::new(Some(shape)),
        path: (!file.is_empty()).then(|| ctx.out_path(file)),
    }))
}

struct Metrics {
    eval: Evaluator,
    path: Option<PathBuf>,
}

/// The ground truth and estimates of one frame as metric samples (`None` without ground truth).
pub fn samples(
    frame: &Frame,
    states: Option<&HandStates>,
) -> Option<(Vec<TruthSample>, Vec<EstimateSample>)> {
    let gt = frame.ground_truth.as_ref()?;
    let truth = gt
        .hands
        .iter()
        .map(|h| TruthSample {
            side: h.side,
            keypoints: h.keypoints,
            betas: h.pose.as_ref().map(|p| p.betas.to_vec()).unwrap_or_default(),
        })
        .collect();
    let est = states
        .map(|s| {
            s.hands
                .iter()
                .map(|h| EstimateSample {
                    side: h.side,
                    status: h.status,
                    keypoints: h.keypoints,
                    betas: h.pose.betas.to_vec(),
                })
                .collect()
        })
        .unwrap_or_default();
    Some((truth, est))
}

impl Node for Metrics {
    fn process(&mut self, _: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        if let Some((truth, est)) = samples(frame, inputs.get(STATES)?) {
            self.eval.add_frame(&truth, &est);
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        let json = serde_json::to_string_pretty(&self.eval.report())
            .map_err(|e| NodeError::with_context("metrics report", e))?;
        std::fs::write(path, json + "\n").map_err(|e| NodeError::with_context(path.display(), e))
    }

    fn summary(&self) -> Option<String> {
        (self.eval.frames() > 0).then(|| self.eval.report().table())
    }
}
