//! Segment labels d(F) per pixel of a detected hand (paper §3.1: the sets S2d): the `correspond`
//! stage between the detector's correspondence image F and segment-constrained matching.
//!
//! A pixel gets a label when the mask is set there and its F is usable: every channel finite and
//! inside [0, 1] (up to [`RANGE_TOLERANCE`]). Anything else is [`LabelledHand::INVALID`], so a
//! network's garbage never reaches the clamping of `label_of` as if it were a real colour.

use sharpy_geometry::Image;
use sharpy_hand::CorrespondenceSpace;
use sharpy_messages::{DetectedHand, LabelledHand, NUM_LABELS};
use thiserror::Error;

/// How far outside [0, 1] a channel of F may lie and still count as valid (rounding of a
/// network's sigmoid output or of a blur).
pub const RANGE_TOLERANCE: f32 = 1e-3;

/// Mask values at or above this count as "hand" (masks are 0/255, blurred ones in between).
pub const MASK_THRESHOLD: u8 = 128;

/// Why a detection cannot be labelled.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LabelError {
    /// The mask and the correspondence image of a detection differ in size.
    #[error("detection of the {side} hand: mask is {mask:?} but F is {corr:?} pixels")]
    SizeMismatch {
        /// Which hand.
        side: &'static str,
        /// Mask size (width, height).
        mask: (u32, u32),
        /// Correspondence image size (width, height).
        corr: (u32, u32),
    },
    /// The box does not match the crop size.
    #[error("detection of the {side} hand: box is {bbox:?} but its crops are {crop:?} pixels")]
    BoxMismatch {
        /// Which hand.
        side: &'static str,
        /// Box width, height.
        bbox: (u32, u32),
        /// Crop width, height.
        crop: (u32, u32),
    },
}

/// Counts of what happened to a detection's mask pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LabelStats {
    /// Mask pixels.
    pub mask_pixels: u32,
    /// Mask pixels with a valid label.
    pub labelled: u32,
    /// Mask pixels whose F had a non-finite channel.
    pub non_finite: u32,
    /// Mask pixels whose F lay outside [0, 1]³.
    pub out_of_range: u32,
}

/// d(F(x, y)) for one pixel (paper §3); a [`PixelFault`] when F is not finite or outside [0, 1]³.
pub fn label_of_pixel(space: &CorrespondenceSpace, f: [f32; 3]) -> Result<u8, PixelFault> {
    if f.iter().any(|c| !c.is_finite()) {
        return Err(PixelFault::NonFinite);
    }
    if f.iter()
        .any(|&c| !(-RANGE_TOLERANCE..=1.0 + RANGE_TOLERANCE).contains(&c))
    {
        return Err(PixelFault::OutOfRange);
    }
    Ok(space.label_of(f))
}

/// Why a mask pixel has no label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFault {
    /// A channel of F is NaN or infinite.
    NonFinite,
    /// A channel of F lies outside [0, 1].
    OutOfRange,
}

/// Labels every pixel of a detection: d(F) inside the mask, [`LabelledHand::INVALID`] elsewhere,
/// with the sizes of the sets S2d.
pub fn label_detection(
    space: &CorrespondenceSpace,
    det: &DetectedHand,
) -> Result<(LabelledHand, LabelStats), LabelError> {
    let side = det.side.name();
    if det.mask.size() != det.correspondence.size() {
        return Err(LabelError::SizeMismatch {
            side,
            mask: det.mask.size(),
            corr: det.correspondence.size(),
        });
    }
    if det.mask.size() != (det.bbox.width(), det.bbox.height()) {
        return Err(LabelError::BoxMismatch {
            side,
            bbox: (det.bbox.width(), det.bbox.height()),
            crop: det.mask.size(),
        });
    }
    let (w, h) = det.mask.size();
    let mut stats = LabelStats::default();
    let mut pixels_per_label = [0u32; NUM_LABELS];
    let mut labels = vec![LabelledHand::INVALID; det.mask.len()];
    for ((out, &m), &f) in labels
        .iter_mut()
        .zip(det.mask.data())
        .zip(det.correspondence.data())
    {
        if m < MASK_THRESHOLD {
            continue;
        }
        stats.mask_pixels += 1;
        match label_of_pixel(space, f) {
            Ok(l) => {
                *out = l;
                stats.labelled += 1;
                if let Some(n) = pixels_per_label.get_mut(l as usize) {
                    *n += 1;
                }
            }
            Err(PixelFault::NonFinite) => stats.non_finite += 1,
            Err(PixelFault::OutOfRange) => stats.out_of_range += 1,
        }
    }
    // The crop size was checked against the mask above, so this cannot fail; map it anyway.
    let labels = Image::from_vec(w, h, labels).map_err(|_| LabelError::SizeMismatch {
        side,
        mask: (w, h),
        corr: det.correspondence.size(),
    })?;
    Ok((
        LabelledHand {
            detection: det.clone(),
            labels,
            pixels_per_label,
        },
        stats,
    ))
}
