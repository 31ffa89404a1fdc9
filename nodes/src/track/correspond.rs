//! The `correspond` node: segment labels d(F) per mask pixel of each detected hand (paper §3.1,
//! the sets S2d), with invalid pixels marked, between the detector and `match`.

use crate::model::{load_models, model_param};
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::{CorrespondenceSpace, PerSide};
use sharpy_messages::{Hands, Labelled};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params, Port,
};
use sharpy_tracking::labels::{LabelStats, label_detection};

// The node's ports: each name with its message type, for its kind and its process alike.
const HANDS: Port<Hands> = Port::new("hands");
const LABELLED: Port<Labelled> = Port::new("labelled");

/// Registers `correspond`.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `correspond` kind.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "correspond",
        "Segment labels d(F) per mask pixel of each hand (the sets S2d); non-finite or out-of-range F is invalid",
        build,
    )
    .input(HANDS.required("detections with mask M and correspondence image F"))
    .output(LABELLED.output("per hand: label image (255 invalid) and pixels per label"))
    .param(model_param())
}

/// The correspondence spaces of both sides, left first.
pub fn load_spaces(ctx: &BuildContext, p: &Params) -> Result<PerSide<CorrespondenceSpace>, BuildError> {
    let models = load_models(ctx, p.str("model")?)?;
    PerSide::try_from_fn(|s| {
        CorrespondenceSpace::new(&models[s]).map_err(|e| BuildError::param_error("model", e))
    })
}

fn build(ctx: &BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    Ok(Box::new(Correspond {
        spaces: load_spaces(ctx, p)?,
        totals: LabelStats::default(),
        hands: 0,
    }))
}

struct Correspond {
    spaces: PerSide<CorrespondenceSpace>,
    totals: LabelStats,
    hands: u64,
}

impl Node for Correspond {
    fn process(
        &mut self,
        ctx: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        // Absence is a message: no detections in → an empty list out.
        let Some(hands) = inputs.get(HANDS)? else {
            outputs.put(
                LABELLED,
                Labelled {
                    frame: ctx.frame,
                    hands: Vec::new(),
                },
            )?;
            return Ok(Flow::Continue);
        };
        let mut out = Labelled {
            frame: hands.frame,
            hands: Vec::with_capacity(hands.hands.len()),
        };
        for det in &hands.hands {
            let space = &self.spaces[det.side];
            let (lab, st) = label_detection(space, det).map_err(NodeError::from_error)?;
            self.totals.mask_pixels += st.mask_pixels;
            self.totals.labelled += st.labelled;
            self.totals.non_finite += st.non_finite;
            self.totals.out_of_range += st.out_of_range;
            self.hands += 1;
            out.hands.push(lab);
        }
        outputs.put(LABELLED, out)?;
        Ok(Flow::Continue)
    }

    fn summary(&self) -> Option<String> {
        let t = &self.totals;
        (self.hands > 0).then(|| {
            format!(
                "{} hands, {:.0} mask pixels each, {:.2} % labelled ({} non-finite, {} out of range)",
                self.hands,
                t.mask_pixels as f64 / self.hands as f64,
                100.0 * t.labelled as f64 / t.mask_pixels.max(1) as f64,
                t.non_finite,
                t.out_of_range
            )
        })
    }
}
