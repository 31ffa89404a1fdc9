//! sharpy's pipeline node kinds — sources, detectors, the tracking stages, uncertainty and sinks —
//! and the registry that graph files draw on.
//!
//! Each module declares its kinds (ports, parameters with defaults, units and docs) and registers
//! them in [`registry`].

#![warn(missing_docs)]

use sharpy_graph::{DuplicateKind, Registry};

#[cfg(feature = "zenoh")]
pub mod bridge;
pub mod detect;
pub mod model;
pub mod sink;
pub mod source;
/// Writing synthetic frames as training data (`sharpy synth export`).
pub use sharpy_synth::export as synth_export;
pub mod track;
pub mod uncertainty;
pub mod util;

/// The README's Rust examples (the node template), compiled with the doctests so they keep
/// compiling.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
pub struct ReadmeExamples;

/// Every node kind sharpy knows.
pub fn registry() -> Registry {
    try_registry().expect("the built-in node kinds have names of their own")
}

/// [`registry`], or the name that two built-in kinds share.
pub fn try_registry() -> Result<Registry, DuplicateKind> {
    let mut r = Registry::new();
    util::register(&mut r)?;
    detect::register(&mut r)?;
    track::register(&mut r)?;
    uncertainty::register(&mut r)?;
    sink::register(&mut r)?;
    source::register(&mut r)?;
    #[cfg(feature = "zenoh")]
    {
        bridge::publish::register(&mut r)?;
        bridge::subscribe::register(&mut r)?;
        bridge::ros2::register(&mut r)?;
    }
    #[cfg(not(feature = "zenoh"))]
    for kind in ["zenoh_publish", "zenoh_subscribe", "ros2_subscribe"] {
        r.note_absent(
            kind,
            "sharpy was built without the zenoh bridge (cargo feature \"zenoh\", on by default); rebuild without --no-default-features",
        );
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_built_in_kinds_have_names_of_their_own() {
        let r = super::try_registry().expect("no name registered twice");
        assert!(r.kinds().count() >= 17);
    }
}
