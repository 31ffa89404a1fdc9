//! The hand model every node of a pipeline shares: the `model` parameter (the built-in hand or a
//! user's right-hand MANO `.npz`, whose mirror image is the left hand) and its loading.

use sharpy_hand::npz::{BUILTIN_MODEL, is_builtin, load_hand_pair};
use sharpy_hand::{HandModel, PerSide};
use sharpy_io::MeshTopology;
use sharpy_runtime::{BuildContext, BuildError, ParamSpec, Params};

/// The `model` parameter, identical on every node that needs the hand model.
pub fn model_param() -> ParamSpec {
    ParamSpec::path(
        "model",
        Some(BUILTIN_MODEL),
        "hand model: `builtin` or a right-hand MANO-format .npz (the left hand is its mirror)",
    )
}

/// The left and right models named by a `model` parameter, left first
/// ([`sharpy_hand::npz::load_hand_pair`]: the built-in hands, or a right-hand `.npz` and its
/// mirror image), the path resolved as the node's other paths are.
pub fn load_models(ctx: &BuildContext, model: &str) -> Result<PerSide<HandModel>, BuildError> {
    let path = (!is_builtin(model)).then(|| ctx.resolve_path(model));
    // The loader's errors already name the file and the array.
    load_hand_pair(path.as_deref()).map_err(|e| BuildError::param_error("model", e))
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
