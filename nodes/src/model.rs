//! The hand model every node of a pipeline shares: the `model` parameter (the built-in hand or a
//! user's right-hand MANO `.npz`, whose mirror image is the left hand) and its loading.

use sharpy_hand::builtin::{builtin_hand, mirror};
use sharpy_hand::npz::load_npz;
use sharpy_hand::{HandModel, PerSide, Side};
use sharpy_io::MeshTopology;
use sharpy_runtime::{BuildContext, BuildError, ParamSpec, Params};

/// The `model` parameter, identical on every node that needs the hand model.
pub fn model_param() -> ParamSpec {
    ParamSpec::path(
        "model",
        Some("builtin"),
        "hand model: `builtin` or a right-hand MANO-format .npz (the left hand is its mirror)",
    )
}

/// The left and right models named by a `model` parameter, left first: the built-in hands, or a
/// right-hand `.npz` and its mirror image. One convention for every node, so that the synthetic
/// source, the tracker and the sinks always agree on a vertex's meaning.
pub fn load_models(ctx: &BuildContext, model: &str) -> Result<PerSide<HandModel>, BuildError> {
    if model.is_empty() || model == "builtin" {
        return Ok(PerSide::from_fn(builtin_hand));
    }
    let path = ctx.resolve_path(model);
    // The loader's errors already name the file and the array.
    let right = load_npz(&path, Side::Right).map_err(|e| BuildError::param_error("model", e))?;
    Ok(PerSide::new(mirror(right.clone()), right))
}

/// The mesh topology (faces and segment labels) of both sides of the hand the `model`
/// parameter names: what the Foxglove sinks draw the tracked vertices with.
pub fn load_topology(ctx: &BuildContext, params: &Params) -> Result<PerSide<MeshTopology>, BuildError> {
    let model = params.str("model")?;
    let models = load_models(ctx, model)?;
    PerSide::try_from_fn(|s| {
        MeshTopology::from_model(&models[s]).map_err(|e| BuildError::param_context("model", model, e))
    })
}
