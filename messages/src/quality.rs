//! How well each fitted hand explains its frame (depth residual and silhouette agreement of the
//! rendered fit), as `refine` measures it for its surface test and the `quality` sink reports it.

use serde::Serialize;
use sharpy_core::PerSide;

/// How well one fitted hand explains one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct HandFrameQuality {
    /// Median |z_fit − z_observed| over the compared pixels (mm); `None` without such pixels.
    pub depth_residual_mm: Option<f64>,
    /// Median z_fit − z_observed over the compared pixels (mm; positive: the fit lies behind).
    pub depth_bias_mm: Option<f64>,
    /// Pixels where the mask, the fit and a depth measurement meet (the residual's support).
    pub depth_pixels: u32,
    /// |mask ∩ fit| / |mask|; `None` without a mask or with an empty one.
    pub fit_covers_mask: Option<f64>,
    /// |mask ∩ fit| / |fit|; `None` without a mask or where the fit covers no pixel.
    pub mask_covers_fit: Option<f64>,
    /// Pixels of the hand mask.
    pub mask_pixels: u32,
    /// Pixels the rendered fit covers.
    pub fit_pixels: u32,
}

/// The fit qualities of a frame's hands, per side: `None` for a side not fitted or not measured
/// (no mask, no depth), which a consumer then measures itself.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FitQualities {
    /// Frame index.
    pub frame: u64,
    /// Each side's fit quality, against that side's detection mask.
    pub hands: PerSide<Option<HandFrameQuality>>,
}
