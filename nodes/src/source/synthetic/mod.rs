//! The `synthetic` source: scripted sequences of the built-in (or a loaded) hand in front of an
//! RGB-D camera, with realistic depth and full ground truth — the embedded default input.
//!
//! Modules, in the order a frame is made: [`sequences`] (scripted motions in the anatomical
//! space), [`generator`] (placement, skinning, per-frame driver), [`scene`] (static background),
//! [`render`] (hands, ball, forearm; ground-truth images), [`depth_noise`] (sensor model),
//! [`rng`] (deterministic randomness).

pub mod depth_noise;
pub mod generator;
pub mod render;
pub mod rng;
pub mod scene;
pub mod sequences;

pub use generator::{Assets, Generator, Hands, Photos, SynthConfig, SynthError, View, load_photos};
pub use sequences::{SEQUENCE_NAMES, Sequence};

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_hand::builtin::mismatch::{Mismatch, mismatched_hand};
use sharpy_hand::{NUM_BETAS, Side};
use sharpy_messages::Frame;
use sharpy_runtime::{
    BuildContext, BuildError, Flow, FrameContext, Inputs, Node, NodeError, NodeKind, OutputSpec, Outputs,
    ParamSpec, Params,
};
use std::sync::Arc;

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
    .output(OutputSpec::of::<Frame>(
        "frame",
        "colour, depth (mm), intrinsics and ground truth",
    ))
    .param(ParamSpec::choice(
        "sequence",
        "tour",
        SEQUENCE_NAMES,
        "motion: abduction ×3, hyperextension ×3, fist ×2, ball_rotation, hidden_finger, crossing (side: both, one hand passes in front of the other), random, or tour = the first four and random in turn",
    ))
    .param(ParamSpec::int(
        "frames",
        120,
        1,
        1_000_000,
        "frames",
        "length; the whole script plays over it",
    ))
    .param(ParamSpec::choice(
        "side",
        "right",
        &["right", "left", "both"],
        "which hand(s); both = side by side",
    ))
    .param(ParamSpec::float(
        "distance",
        0.5,
        0.2,
        3.0,
        "m",
        "distance of the wrist from the camera",
    ))
    .param(ParamSpec::int(
        "width",
        640,
        16,
        4096,
        "px",
        "image width (intrinsics: VGA camera scaled)",
    ))
    .param(ParamSpec::int("height", 480, 16, 4096, "px", "image height"))
    .param(ParamSpec::int(
        "seed",
        0,
        0,
        i64::MAX,
        "",
        "seed of shape, random motion, scene and noise",
    ))
    .param(ParamSpec::floats(
        "shape",
        &[0.0; NUM_BETAS],
        Some(NUM_BETAS),
        "",
        "shape coefficients β (10)",
    ))
    .param(ParamSpec::bool(
        "random_shape",
        false,
        "draw β from N(0, 0.8²) by seed instead of `shape`",
    ))
    .param(ParamSpec::bool(
        "noise",
        true,
        "sensor model: depth noise σ = 1.5 mm·(z/0.5 m)², edge loss, flying pixels, dropout; colour noise",
    ))
    .param(ParamSpec::float(
        "dropout",
        0.005,
        0.0,
        1.0,
        "",
        "probability of a missing depth pixel anywhere (with noise)",
    ))
    .param(ParamSpec::float(
        "edge_missing",
        0.4,
        0.0,
        1.0,
        "",
        "probability of a missing pixel on a depth edge (with noise)",
    ))
    .param(ParamSpec::float(
        "edge_flying",
        0.25,
        0.0,
        1.0,
        "",
        "probability of a flying pixel on a depth edge (with noise)",
    ))
    .param(ParamSpec::float(
        "fps",
        30.0,
        1.0,
        1000.0,
        "Hz",
        "frame rate (timestamps)",
    ))
    .param(ParamSpec::float(
        "skin_tone",
        0.3,
        0.0,
        1.0,
        "",
        "skin colour, 0 light … 1 dark",
    ))
    .param(ParamSpec::bool(
        "forearm",
        true,
        "draw a forearm below the wrist (not part of the hand mask)",
    ))
    .param(ParamSpec::path(
        "model",
        Some("builtin"),
        "hand model to render: `builtin`, `mismatched` (outside the built-in hand's shape space: a finer mesh, other bone proportions, a bumpy skin; for tracking a hand the tracker's model cannot be) or a right-hand MANO-format .npz (the left hand is its mirror)",
    ))
}

/// The `model` value that renders the built-in hand changed beyond its shape space
/// ([`sharpy_hand::builtin::mismatch`]).
pub const MISMATCHED_MODEL: &str = "mismatched";

/// Reads the node's parameters into a generator configuration.
pub fn config_from_params(params: &Params) -> Result<SynthConfig, BuildError> {
    let sequence = Sequence::from_name(params.str("sequence")?)
        .ok_or_else(|| BuildError::param("sequence", format!("not one of {}", SEQUENCE_NAMES.join(", "))))?;
    let hands = match params.str("side")? {
        "left" => Hands::Left,
        "right" => Hands::Right,
        "both" => Hands::Both,
        other => {
            return Err(BuildError::param(
                "side",
                format!("\"{other}\" is not left, right or both"),
            ));
        }
    };
    let shape = params.floats("shape")?;
    let betas: [f64; NUM_BETAS] = shape.try_into().map_err(|_| {
        BuildError::param(
            "shape",
            format!("expected {NUM_BETAS} values, got {}", shape.len()),
        )
    })?;
    if betas.iter().any(|b| !b.is_finite()) {
        return Err(BuildError::param("shape", "values must be finite"));
    }
    let dim = |name: &str| -> Result<u32, BuildError> {
        u32::try_from(params.i64(name)?).map_err(|_| BuildError::param(name, "out of range"))
    };
    let depth_noise = depth_noise::DepthNoise {
        dropout: params.f64("dropout")? as f32,
        edge_missing: params.f64("edge_missing")? as f32,
        edge_flying: params.f64("edge_flying")? as f32,
        ..Default::default()
    };
    Ok(SynthConfig {
        sequence,
        frames: params.usize("frames")?,
        hands,
        distance: params.f64("distance")?,
        width: dim("width")?,
        height: dim("height")?,
        seed: params.i64("seed")?.max(0) as u64,
        betas,
        random_shape: params.bool("random_shape")?,
        noise: params.bool("noise")?,
        depth_noise,
        fps: params.f64("fps")?,
        skin_tone: params.f64("skin_tone")?,
        forearm: params.bool("forearm")?,
        randomize: false,
        view: View::ThirdPerson,
        photos: Photos::default(),
    })
}

/// Loads the hand models named by the `model` parameter.
pub fn load_assets(ctx: &BuildContext, model: &str) -> Result<Assets, BuildError> {
    if model == "builtin" || model.is_empty() {
        return Assets::builtin().map_err(|e| BuildError::Other(e.to_string()));
    }
    if model == MISMATCHED_MODEL {
        let m = Mismatch::default();
        let (left, right) = (mismatched_hand(Side::Left, &m), mismatched_hand(Side::Right, &m));
        return Assets::from_models(left, right)
            .map_err(|e| BuildError::param("model", format!("{model}: {e}")));
    }
    let models = crate::model::load_models(ctx, model)?;
    Assets::from_models(models.left, models.right)
        .map_err(|e| BuildError::param("model", format!("{model}: {e}")))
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
        let generator =
            Generator::with_assets(cfg, Arc::new(assets)).map_err(|e| BuildError::Other(e.to_string()))?;
        Ok(SyntheticSource { generator, frames })
    }
}

impl Node for SyntheticSource {
    fn process(&mut self, ctx: &FrameContext, _: &Inputs, outputs: &mut Outputs) -> Result<Flow, NodeError> {
        if ctx.frame >= self.frames {
            return Ok(Flow::EndOfStream);
        }
        let frame = self
            .generator
            .frame(ctx.frame)
            .map_err(|e| NodeError::new(format!("frame {}: {e}", ctx.frame)))?;
        outputs.put("frame", frame)?;
        Ok(Flow::Continue)
    }

    fn expected_frames(&self) -> Option<u64> {
        Some(self.frames)
    }
}
