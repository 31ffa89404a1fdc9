//! The `oracle` node's parameters for the network-like mistakes that follow what is hidden (a whole
//! finger labelled as its neighbour, hidden surfaces bleeding over their occluders).
//!
//! The mistakes themselves are `sharpy_detection::occlusion`.

use sharpy_detection::occlusion::{FingerSwap, Occlusion, SWAP_AS, SWAP_FINGERS};
use sharpy_runtime::{BuildError, Params};

sharpy_runtime::node_config! {
    /// The parameters of both mistakes, for the oracle kind.
    pub struct OcclusionConfig {
        /// mask and F of hidden surfaces run this far over their occluder (ball, forearm, a finger in front); 0 = off
        occlusion_bleed: usize = 0 => count(0, 32, "px"),
        /// finger whose pixels (segments 1-3) are all labelled as finger swap_as, in frames swap_first..=swap_last
        swap_finger: String = "none".to_string() => choice(SWAP_FINGERS),
        /// the finger it is taken for; neighbour: thumb→index, index→middle, middle→ring, ring→pinky, pinky→ring
        swap_as: String = "neighbour".to_string() => choice(SWAP_AS),
        /// first frame of the swap
        swap_first: i64 = 0 => int(0, i64::MAX, ""),
        /// last frame of the swap (-1: to the end)
        swap_last: i64 = -1 => int(-1, i64::MAX, ""),
    }
}

/// Both mistakes from the oracle's parameters ([`OcclusionConfig`]).
pub fn occlusion_from_params(p: &Params) -> Result<Occlusion, BuildError> {
    let c = OcclusionConfig::from_params(p)?;
    let swap = FingerSwap::new(&c.swap_finger, &c.swap_as, c.swap_first, c.swap_last)
        .map_err(|e| BuildError::param_error(e.field(), e))?;
    Ok(Occlusion {
        swap,
        bleed: c.occlusion_bleed as u32,
    })
}
