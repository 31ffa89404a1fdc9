//! The `synthetic` source node: scripted sequences of the built-in (or a loaded) hand in front of
//! an RGB-D camera, with realistic depth and full ground truth — the embedded default input. The
//! world itself is the `sharpy-synth` crate, re-exported here.

pub use sharpy_synth::{
    Assets, Generator, HandSet, PhotoError, Photos, SEQUENCE_NAMES, Sequence, SynthConfig, SynthError, View,
    depth_noise, generator, load_photos, render, rng, scene, sequences,
};

use depth_noise::DepthNoise;
use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::builtin::mismatch::{Mismatch, mismatched_hand};
use sharpy_hand::npz::{BUILTIN_MODEL, is_builtin};
use sharpy_hand::{NUM_BETAS, Side};
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, Outputs, Params,
};
use std::sync::Arc;

use super::FRAME;

/// Registers the `synthetic` kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(kind())?;
    Ok(())
}

/// The `synthetic` node kind: ports and parameters.
pub fn kind() -> NodeKind {
    NodeKind::new(
        "synthetic",
        "Scripted RGB-D sequences of a synthetic hand with realistic depth and full ground truth",
        |ctx, params| Ok(Box::new(SyntheticSource::build(ctx, params)?)),
    )
    .output(FRAME.output("colour, depth (mm), intrinsics and ground truth"))
    .params(SyntheticConfig::specs())
}

sharpy_runtime::node_config! {
    /// The `synthetic` node's parameters; their defaults are `SynthConfig`'s and `DepthNoise`'s.
    pub struct SyntheticConfig {
        /// motion: abduction ×3, hyperextension ×3, fist ×2, ball_rotation, hidden_finger, crossing (side: both, one hand passes in front of the other), random, or tour = the first four and random in turn
        sequence: String = SynthConfig::default().sequence.name().to_string() => choice(SEQUENCE_NAMES),
        /// length; the whole script plays over it
        frames: usize = SynthConfig::default().frames => count(1, 1_000_000, "frames"),
        /// which hand(s); both = side by side
        side: HandSet = SynthConfig::default().hands => choice_of(),
        /// distance of the wrist from the camera
        distance: f64 = SynthConfig::default().distance => float(0.2, 3.0, "m"),
        /// image width (intrinsics: VGA camera scaled)
        width: u32 = SynthConfig::default().width => count(16, 4096, "px"),
        /// image height
        height: u32 = SynthConfig::default().height => count(16, 4096, "px"),
        /// seed of shape, random motion, scene and noise
        seed: i64 = SynthConfig::default().seed as i64 => int(0, i64::MAX, ""),
        /// shape coefficients β (10)
        shape: Vec<f64> = SynthConfig::default().betas.to_vec() => floats(Some(NUM_BETAS), ""),
        /// draw β from N(0, 0.8²) by seed instead of `shape`
        random_shape: bool = SynthConfig::default().random_shape => flag(),
        /// sensor model: depth noise σ = 1.5 mm·(z/0.5 m)², edge loss, flying pixels, dropout; colour noise
        noise: bool = SynthConfig::default().noise => flag(),
        /// probability of a missing depth pixel anywhere (with noise)
        dropout: f32 = DepthNoise::default().dropout => float(0.0, 1.0, ""),
        /// probability of a missing pixel on a depth edge (with noise)
        edge_missing: f32 = DepthNoise::default().edge_missing => float(0.0, 1.0, ""),
        /// probability of a flying pixel on a depth edge (with noise)
        edge_flying: f32 = DepthNoise::default().edge_flying => float(0.0, 1.0, ""),
        /// frame rate (timestamps)
        fps: f64 = SynthConfig::default().fps => float(1.0, 1000.0, "Hz"),
        /// skin colour, 0 light … 1 dark
        skin_tone: f64 = SynthConfig::default().skin_tone => float(0.0, 1.0, ""),
        /// draw a forearm below the wrist (not part of the hand mask)
        forearm: bool = SynthConfig::default().forearm => flag(),
        /// hand model to render: `builtin`, `mismatched` (outside the built-in hand's shape space: a finer mesh, other bone proportions, a bumpy skin; for tracking a hand the tracker's model cannot be) or a right-hand MANO-format .npz (the left hand is its mirror)
        model: String = BUILTIN_MODEL.to_string() => path(),
    }
}

/// The `model` value that renders the built-in hand changed beyond its shape space
/// ([`sharpy_hand::builtin::mismatch`]).
pub const MISMATCHED_MODEL: &str = "mismatched";

/// Reads the node's parameters into a generator configuration.
pub fn config_from_params(params: &Params) -> Result<SynthConfig, BuildError> {
    let c = SyntheticConfig::from_params(params)?;
    let sequence = Sequence::from_name(&c.sequence)
        .ok_or_else(|| BuildError::param("sequence", format!("not one of {}", SEQUENCE_NAMES.join(", "))))?;
    let betas: [f64; NUM_BETAS] = c.shape.as_slice().try_into().map_err(|_| {
        BuildError::param(
            "shape",
            format!("expected {NUM_BETAS} values, got {}", c.shape.len()),
        )
    })?;
    if betas.iter().any(|b| !b.is_finite()) {
        return Err(BuildError::param("shape", "values must be finite"));
    }
    let depth_noise = DepthNoise {
        dropout: c.dropout,
        edge_missing: c.edge_missing,
        edge_flying: c.edge_flying,
        ..Default::default()
    };
    Ok(SynthConfig {
        sequence,
        frames: c.frames,
        hands: c.side,
        distance: c.distance,
        width: c.width,
        height: c.height,
        seed: c.seed.max(0) as u64,
        betas,
        random_shape: c.random_shape,
        noise: c.noise,
        depth_noise,
        fps: c.fps,
        skin_tone: c.skin_tone,
        forearm: c.forearm,
        // The randomised training scenes are the export's (`sharpy synth export`), not the node's.
        ..SynthConfig::default()
    })
}

/// Loads the hand models named by the `model` parameter.
pub fn load_assets(ctx: &BuildContext, model: &str) -> Result<Assets, BuildError> {
    if is_builtin(model) {
        return Assets::builtin().map_err(|e| BuildError::param_context("model", BUILTIN_MODEL, e));
    }
    if model == MISMATCHED_MODEL {
        let m = Mismatch::default();
        let (left, right) = (mismatched_hand(Side::Left, &m), mismatched_hand(Side::Right, &m));
        return Assets::from_models(left, right).map_err(|e| BuildError::param_context("model", model, e));
    }
    let models = crate::model::load_models(ctx, model)?;
    Assets::from_models(models.left, models.right).map_err(|e| BuildError::param_context("model", model, e))
}

/// The source node.
pub struct SyntheticSource {
    generator: Generator,
    frames: u64,
}

impl SyntheticSource {
    /// Builds the source from its parameters.
    pub fn build(ctx: &BuildContext, params: &Params) -> Result<Self, BuildError> {
        let cfg = config_from_params(params)?;
        let assets = load_assets(ctx, params.str("model")?)?;
        let frames = cfg.frames as u64;
        // The camera and the hands together: no one parameter is at fault.
        let generator = Generator::with_assets(cfg, Arc::new(assets)).map_err(BuildError::setup)?;
        Ok(SyntheticSource { generator, frames })
    }
}

impl Node for SyntheticSource {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        if ctx.frame >= self.frames {
            return Ok(Flow::EndOfStream);
        }
        let frame = self.generator.frame(ctx.frame).map_err(NodeError::from_error)?;
        outputs.put(FRAME, frame)?;
        Ok(Flow::Continue)
    }

    fn expected_frames(&self) -> Option<u64> {
        Some(self.frames)
    }
}
