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

/// Why a results file cannot be evaluated; names the file.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The file cannot be opened or a row is invalid.
    #[error("{path}: {source}")]
    Results {
        /// The results file.
        path: String,
        /// What went wrong (with the line number for a bad row).
        source: sharpy_tracking::metrics::MetricsError,
    },
    /// The shape model cannot be loaded.
    #[error("--model {model}: {source}")]
    Model {
        /// The model argument.
        model: String,
        /// What went wrong.
        #[source]
        source: BuildError,
    },
    /// The shape model loads but has no usable shape space.
    #[error("--model {model}: {source}")]
    ShapeModel {
        /// The model argument.
        model: String,
        /// What is wrong with it.
        #[source]
        source: sharpy_tracking::metrics::MetricsError,
    },
}

/// `sharpy eval`: recomputes the metrics sink's report from a `jsonl` sink's results file, with
/// the shape error on `model` (`builtin` or a right-hand MANO-format .npz, as the nodes take it).
pub fn evaluate_file(
    path: &std::path::Path,
    model: &str,
) -> Result<sharpy_tracking::metrics::MetricsReport, EvalError> {
    let ctx = BuildContext {
        node_id: "eval".to_string(),
        out_dir: PathBuf::new(),
        base_dir: PathBuf::from("."),
    };
    let m = load_models(&ctx, model).map_err(|source| EvalError::Model {
        model: model.to_string(),
        source,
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
    sharpy_tracking::metrics::evaluate_jsonl(std::io::BufReader::new(file), Some(shape)).map_err(results_err)
}
