//! Detectors as nodes: per frame, the hands with box, side, mask M and correspondence image F
//! (paper §3.1). `oracle` reads them from a synthetic frame's ground truth; the learned `network`
//! and `mediapipe_hands` sit beside it. The algorithms live in `sharpy-detection`.

use sharpy_graph::{DuplicateKind, Registry};

#[cfg(feature = "network")]
pub mod mediapipe;
#[cfg(feature = "network")]
pub mod network;
pub mod occlusion;
pub mod oracle;

/// Registers the detector kinds.
pub fn register(r: &mut Registry) -> Result<(), DuplicateKind> {
    r.register(oracle::kind())?;
    #[cfg(feature = "network")]
    {
        r.register(network::kind())?;
        r.register(mediapipe::kind())?;
    }
    #[cfg(not(feature = "network"))]
    for kind in ["network", "mediapipe_hands"] {
        r.note_absent(
            kind,
            "sharpy was built without the learned detectors (cargo feature \"network\", on by default); rebuild without --no-default-features",
        );
    }
    Ok(())
}
