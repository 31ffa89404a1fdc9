//! The tracking stages as nodes (paper §3.2–4): `correspond` (d(F)), `match` (C3d, C2d),
//! `initialize` and `refine` (the model fit). The math lives in `sharpy-tracking`.

use sharpy_graph::{DuplicateKind, Registry};

pub mod correspond;
pub mod initialize;
pub mod matching;
pub mod refine;

/// Registers the tracking kinds.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    correspond::register(r)?;
    matching::register(r)?;
    initialize::register(r)?;
    refine::register(r)?;
    Ok(())
}
