//! sharpy's pipeline node kinds — sources, detectors, the tracking stages, uncertainty and sinks —
//! and the registry that graph files draw on.
//!
//! Each module declares its kinds (ports, parameters with defaults, units and docs) and registers
//! them in [`registry`].

#![warn(missing_docs)]

use sharpy_graph::Registry;

pub mod detect;
pub mod model;
pub mod sink;
pub mod source;
pub mod synth_export;
pub mod track;
pub mod uncertainty;
pub mod util;

/// Every node kind sharpy knows.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    util::register(&mut r);
    detect::register(&mut r);
    track::register(&mut r);
    uncertainty::register(&mut r);
    sink::register(&mut r);
    source::register(&mut r);
    r
}
