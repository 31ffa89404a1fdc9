//! Sinks: the pipeline's ends, which write results (JSONL, MCAP, overlays, metrics, fit quality,
//! clinical angles) to the run's output folder and flush them in `finish`.

use sharpy_graph::{DuplicateKind, Registry};

pub mod clinical;
pub mod detector_calibration;
#[cfg(feature = "live")]
pub mod foxglove_live;
pub mod jsonl;
pub mod mcap_writer;
pub mod metrics;
pub mod overlay;
pub mod quality;

/// Registers every sink kind.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    clinical::register(r)?;
    metrics::register(r)?;
    detector_calibration::register(r)?;
    overlay::register(r)?;
    jsonl::register(r)?;
    quality::register(r)?;
    mcap_writer::register(r)?;
    #[cfg(feature = "live")]
    foxglove_live::register(r)?;
    #[cfg(not(feature = "live"))]
    r.note_absent(
        "foxglove_live",
        "sharpy was built without the live view (cargo feature \"live\", on by default); rebuild without --no-default-features",
    );
    Ok(())
}
