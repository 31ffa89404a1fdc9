//! The `oracle` node: box, side, mask M and correspondence image F per hand from a synthetic
//! frame's ground truth, spoilt on demand like a network's output (`sharpy_detection::oracle`).

use super::occlusion::occlusion_from_params;
use sharpy_detection::occlusion::Occlusion;
use sharpy_detection::oracle::{Corruption, detect};
use sharpy_hand::{CorrespondenceSpace, PerSide};
use sharpy_messages::Hands;
use sharpy_runtime::{BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params};

use super::{FRAME, HANDS};

/// The `oracle` kind: ground-truth detections with optional network-like mistakes.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "oracle",
        "Detector from ground truth (synthetic frames): box, side, mask and F per hand, optionally corrupted like a network's output",
        build_oracle,
    )
    .input(FRAME.required("frames with ground truth (hand index and F)"))
    .output(HANDS.output("one detection per visible hand, left first; empty when none"))
    .params(OracleConfig::specs())
    .param(crate::model::model_param())
    .params(super::occlusion::OcclusionConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `oracle` node's own parameters (its corruptions; the occlusion mistakes are
    /// [`super::occlusion::OcclusionConfig`]).
    pub struct OracleConfig {
        /// σ of Gaussian noise on each channel of F (clamped to [0, 1])
        f_noise: f32 = Corruption::default().f_noise => float(0.0, 1.0, ""),
        /// box-blur radius of mask and F at silhouettes
        edge_blur: f32 = Corruption::default().edge_blur => float(0.0, 20.0, "px"),
        /// σ of a mask-normalised Gaussian low-pass of F inside the mask (adjacent fingers' colours blend); 0 = off
        smooth: f32 = Corruption::default().smooth => float(0.0, 20.0, "px"),
        /// F average-pooled to 1/this resolution inside the mask and bilinearly upsampled, as a low-resolution network head; 1 = off
        smooth_scale: usize = Corruption::default().smooth_scale as usize => count(1, 16, ""),
        /// fraction of each finger's pixels given a neighbour finger's hue, as one patch
        mislabel: f32 = Corruption::default().mislabel => float(0.0, 1.0, ""),
        /// fraction of the hand's pixels dropped from the mask
        dropout: f32 = Corruption::default().dropout => float(0.0, 0.9, ""),
        /// number of round holes the dropped pixels form
        dropout_blobs: usize = Corruption::default().dropout_blobs as usize => count(1, 100, ""),
        /// spurious mask pixels near the hand, as a fraction of its pixels, random F
        false_pixels: f32 = Corruption::default().false_pixels => float(0.0, 1.0, ""),
        /// how far outside the hand spurious pixels may lie
        false_margin: usize = Corruption::default().false_margin as usize => count(1, 100, "px"),
        /// a hand with fewer visible pixels is not detected
        min_pixels: usize = 50 => count(1, 1_000_000, "px"),
        /// seed of the corruptions (per frame and hand)
        seed: i64 = Corruption::default().seed as i64 => int(0, i64::MAX, ""),
    }
}

fn build_oracle(ctx: &sharpy_runtime::BuildContext, p: &Params) -> Result<Box<dyn Node>, BuildError> {
    let c = OracleConfig::from_params(p)?;
    let corruption = Corruption {
        f_noise: c.f_noise,
        edge_blur: c.edge_blur,
        smooth: c.smooth,
        smooth_scale: c.smooth_scale as u32,
        mislabel: c.mislabel,
        dropout: c.dropout,
        dropout_blobs: c.dropout_blobs as u32,
        false_pixels: c.false_pixels,
        false_margin: c.false_margin as u32,
        seed: c.seed as u64,
    };
    let models = crate::model::load_models(ctx, p.str("model")?)?;
    let spaces = PerSide::try_from_fn(|s| {
        CorrespondenceSpace::new(&models[s]).map_err(|e| BuildError::param_error("model", e))
    })?;
    Ok(Box::new(Oracle {
        spaces,
        corruption,
        min_pixels: c.min_pixels as u32,
        occlusion: occlusion_from_params(p)?,
        detections: 0,
        frames: 0,
    }))
}

struct Oracle {
    spaces: PerSide<CorrespondenceSpace>,
    corruption: Corruption,
    min_pixels: u32,
    occlusion: Occlusion,
    detections: u64,
    frames: u64,
}

impl Node for Oracle {
    fn process(
        &mut self,
        _: &FrameContext,
        inputs: &Inputs,
        outputs: &mut Outputs,
    ) -> Result<Flow, NodeError> {
        let frame = inputs.require(FRAME)?;
        let mut hands = detect(frame, &self.spaces, &self.corruption, self.min_pixels);
        self.occlusion.apply(frame, &mut hands, &self.spaces);
        self.frames += 1;
        self.detections += hands.len() as u64;
        outputs.put(
            HANDS,
            Hands {
                frame: frame.index,
                hands,
            },
        )?;
        Ok(Flow::Continue)
    }

    fn summary(&self) -> Option<String> {
        Some(format!(
            "{} detections in {} frames",
            self.detections, self.frames
        ))
    }
}
