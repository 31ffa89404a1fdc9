//! Small utility nodes that any pipeline can use: `passthrough` (for wiring and tests) and
//! `null` (a sink that drops frames, to measure a pipeline without output cost).

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_messages::Frame;
use sharpy_runtime::{Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Port};

// The node's ports: each name with its message type, for its kind and its process alike.
const FRAME: Port<Frame> = Port::new("frame");

/// Registers the utility kinds.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(null_kind())?;
    r.register(passthrough_kind())?;
    Ok(())
}

/// The `null` kind.
pub fn null_kind() -> NodeKind {
    NodeKind::new(
        "null",
        "Drops every frame (a sink for timing a pipeline)",
        |_, _| Ok(Box::new(Null)),
    )
    .input(FRAME.optional("frames to drop"))
}

/// The `passthrough` kind.
pub fn passthrough_kind() -> NodeKind {
    NodeKind::new("passthrough", "Forwards each frame unchanged", |_, _| {
        Ok(Box::new(Passthrough))
    })
    .input(FRAME.required("input frames"))
    .output(FRAME.output("the same frames"))
}

struct Null;

impl Node for Null {
    fn process(&mut self, _: &FrameContext, _: &Inputs, _: &mut Outputs) -> Result<Flow, NodeError> {
        Ok(Flow::Continue)
    }
}

struct Passthrough;

impl Node for Passthrough {
    fn process(
        &mut self,
        _: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        if let Some(frame) = inputs.get_arc(FRAME)? {
            outputs.put_arc(FRAME, frame)?;
        }
        Ok(Flow::Continue)
    }
}
