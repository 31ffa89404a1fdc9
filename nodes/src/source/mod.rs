//! Sources: the nodes that bring RGB-D frames (and ground truth, when known) into a pipeline.
//! `synthetic` renders scripted hand sequences; recorded-data sources sit beside it.

use sharpy_graph::{DuplicateKind, Registry};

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
