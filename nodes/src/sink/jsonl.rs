//! The `jsonl` sink: one JSON row per frame (estimates, uncertainty, ground truth) in the run's
//! output folder, flushed per frame; the row format lives in `sharpy_io::jsonl`.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{JsonlWriter, Row};
use sharpy_messages::{Frame, HandStates, Uncertainties};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use std::path::PathBuf;

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");
const STATES: Port<HandStates> = Port::new("states");
const UNCERTAINTY: Port<Uncertainties> = Port::new("uncertainty");

/// Registers the `jsonl` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `jsonl` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "jsonl",
        "Results file: one JSON row per frame (hands, uncertainty, ground truth)",
        |ctx, params| Ok(Box::new(JsonlSink::build(ctx, params)?)),
    )
    .input(FRAME.required("the frame (index, time, ground truth)"))
    .input(STATES.optional("tracked hands"))
    .input(UNCERTAINTY.optional("per-segment and per-parameter verdicts"))
    .params(JsonlConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `jsonl` node's parameters.
    pub struct JsonlConfig {
        /// output file, relative to the run's output folder
        file: String = "results.jsonl".to_string() => path(),
    }
}

/// Writes the results file.
pub struct JsonlSink {
    path: PathBuf,
    writer: Option<JsonlWriter>,
}

impl JsonlSink {
    /// Resolves the output path; the file is created in `start`.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        Ok(Self {
            path: ctx.out_path(&JsonlConfig::from_params(params)?.file),
            writer: None,
        })
    }
}

impl Node for JsonlSink {
    fn start(&mut self) -> Result<(), NodeError> {
        self.writer = Some(JsonlWriter::create(&self.path).map_err(NodeError::from_error)?);
        Ok(())
    }

    fn process(&mut self, _: &FrameContext, inputs: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let row = Row::new(frame, inputs.get(STATES)?, inputs.get(UNCERTAINTY)?);
        let w = self.writer.as_mut().ok_or("results file was not opened")?;
        w.write(&row).map_err(NodeError::from_error)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self) -> Result<(), NodeError> {
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(NodeError::from_error)?;
        }
        Ok(())
    }
}
