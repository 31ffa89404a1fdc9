//! Sources: the nodes that bring RGB-D frames (and ground truth, when known) into a pipeline.
//! `synthetic` renders scripted hand sequences; recorded-data sources sit beside it.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_io::{DepthRegistration, read_calibration};
use sharpy_runtime::{BuildContext, BuildError};

pub mod folder;
pub mod mcap_reader;
pub mod synthetic;

/// Registers the source kinds.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    synthetic::register(r)?;
    folder::register(r)?;
    mcap_reader::register(r)?;
    Ok(())
}

/// The `calibration` parameter of a source whose depth may come from a depth camera of its own:
/// the registration its calibration file describes, or `None` for an empty path (depth already
/// registered). A file that cannot be read or is not a valid calibration is refused with its
/// name and the field.
pub(crate) fn depth_registration(
    ctx: &BuildContext,
    path: &str,
) -> Result<Option<DepthRegistration>, BuildError> {
    if path.trim().is_empty() {
        return Ok(None);
    }
    let path = ctx.resolve_path(path);
    let rig = read_calibration(&path).map_err(|e| BuildError::param("calibration", e.to_string()))?;
    DepthRegistration::new(&rig)
        .map(Some)
        .map_err(|e| BuildError::param("calibration", format!("{}: {e}", path.display())))
}
