//! Detectors as nodes: per frame, the hands with box, side, mask M and correspondence image F
//! (paper §3.1). `oracle` reads them from a synthetic frame's ground truth; the learned `network`
//! and `mediapipe_hands` sit beside it. The algorithms live in `sharpy-detection`.

use sharpy_graph::{DuplicateKind, Registry};
use sharpy_messages::{Frame, Hands};
use sharpy_runtime::Port;

// Every detector reads the frame and gives hands on ports of the same names, so that a graph
// swaps one detector for another without touching its edges.
pub(crate) const FRAME: Port<Frame> = Port::new("frame");
pub(crate) const HANDS: Port<Hands> = Port::new("hands");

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
