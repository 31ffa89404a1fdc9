//! Fit quality without ground truth: whether each fitted hand explains what the camera saw (depth
//! residual, silhouette agreement) and whether the track is plausible over time (bone-length
//! spread, left/right asymmetry, keypoint jitter, lost share). The `quality` sink reports it.
//!
//! Definitions (per hand and frame; the fitted mesh rendered alone, the detector's hand mask):
//! - depth residual = median over the mask's pixels that the fit covers and the camera measured
//!   of |z_fit − z_observed| (mm); the depth bias is the same median of z_fit − z_observed, so a
//!   positive bias is a fit behind the observed surface;
//! - the fit covers the mask = |mask ∩ fit| / |mask|; the mask covers the fit = |mask ∩ fit| /
//!   |fit|. Without a mask (no detector output wired) the fit's own pixels stand in for it, and
//!   only the residual is meaningful.
//!
//! Over the recording (fits not reported lost only):
//! - bone spread = the standard deviation over frames of each of the 20 bone lengths (keypoint to
//!   its parent, mm), per side; left/right difference = |mean_left − mean_right| per bone;
//! - jitter = ‖k(t+1) − 2·k(t) + k(t−1)‖ over keypoints and consecutive frame triples (mm per
//!   frame²): the acceleration a steady hand would not have;
//! - lost share = fits reported lost / fits.

use serde::Serialize;
use sharpy_core::keypoints::{NUM_BONES, bones};
use sharpy_core::vec3::{norm, sub};
use sharpy_core::{PerSide, Side};
use sharpy_geometry::{Image, VisBuffer};
use sharpy_hand::NUM_KEYPOINTS;

use crate::stats::quantile;

pub use sharpy_messages::HandFrameQuality;

/// A hand mask in full-image pixels: `mask` covers exactly the box at `origin` (x, y).
#[derive(Clone, Copy, Debug)]
pub struct MaskInImage<'a> {
    /// The mask (non-zero = hand).
    pub mask: &'a Image<u8>,
    /// Its top-left pixel in the full image.
    pub origin: [u32; 2],
}

impl MaskInImage<'_> {
    fn contains(&self, x: u32, y: u32) -> bool {
        let (Some(mx), Some(my)) = (x.checked_sub(self.origin[0]), y.checked_sub(self.origin[1])) else {
            return false;
        };
        self.mask.get(mx, my).is_some_and(|&m| m > 0)
    }

    fn count(&self) -> u32 {
        self.mask.data().iter().filter(|&&m| m > 0).count() as u32
    }
}

/// The depth residual and silhouette agreement of one hand: `fit` is the hand's mesh rendered
/// alone (resolved depth), `depth` the frame's depth in mm (0 = no measurement), `mask` the
/// detector's hand mask if there is one.
pub fn hand_frame_quality(
    fit: &VisBuffer,
    depth: &Image<u16>,
    mask: Option<MaskInImage<'_>>,
) -> HandFrameQuality {
    let mut residuals = Vec::new();
    let (mut fit_pixels, mut both) = (0u32, 0u32);
    for (x, y, sample) in fit.covered() {
        fit_pixels += 1;
        if mask.is_some_and(|m| !m.contains(x, y)) {
            continue;
        }
        both += 1;
        match depth.get(x, y) {
            Some(&d) if d > 0 => residuals.push(1000.0 * sample.depth as f64 - d as f64),
            _ => {}
        }
    }
    let mask_pixels = mask.map_or(0, |m| m.count());
    let ratio = |num: u32, den: u32| (mask.is_some() && den > 0).then(|| num as f64 / den as f64);
    let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    HandFrameQuality {
        depth_residual_mm: median(&mut abs),
        depth_bias_mm: median(&mut residuals),
        depth_pixels: abs.len() as u32,
        fit_covers_mask: ratio(both, mask_pixels),
        mask_covers_fit: ratio(both, fit_pixels),
        mask_pixels,
        fit_pixels,
    }
}

/// One side's fits over the recording, as they arrive.
#[derive(Clone, Debug, Default)]
struct SideTrack {
    fits: u64,
    lost: u64,
    /// Bone lengths (mm) of each fit not lost.
    bones: Vec<[f64; NUM_BONES]>,
    /// The last two fits not lost, with their frame indices, for the jitter.
    recent: Vec<(u64, [[f64; 3]; NUM_KEYPOINTS])>,
    /// Keypoint accelerations (mm per frame²).
    jitter: Vec<f64>,
    residuals: Vec<f64>,
    biases: Vec<f64>,
    fit_covers_mask: Vec<f64>,
    mask_covers_fit: Vec<f64>,
}

/// The recording-level quality figures, gathered frame by frame.
#[derive(Clone, Debug, Default)]
pub struct QualityReport {
    sides: PerSide<SideTrack>,
}

/// One side's figures over the recording.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SideSummary {
    /// Fits of this side.
    pub fits: u64,
    /// Share of them reported lost.
    pub lost_share: Option<f64>,
    /// Median over fits of the per-frame depth residual (mm).
    pub depth_residual_mm: Option<f64>,
    /// Median over fits of the per-frame depth bias (mm; positive: behind the observed surface).
    pub depth_bias_mm: Option<f64>,
    /// Median over fits of |mask ∩ fit| / |mask|.
    pub fit_covers_mask: Option<f64>,
    /// Median over fits of |mask ∩ fit| / |fit|.
    pub mask_covers_fit: Option<f64>,
    /// Mean length of each bone (mm), child keypoint order.
    pub bone_mean_mm: Option<[f64; NUM_BONES]>,
    /// Standard deviation of each bone length over the fits (mm).
    pub bone_std_mm: Option<[f64; NUM_BONES]>,
    /// The largest of `bone_std_mm`.
    pub bone_std_max_mm: Option<f64>,
    /// Median keypoint acceleration over consecutive frame triples (mm per frame²).
    pub jitter_median_mm: Option<f64>,
    /// Its 95th percentile.
    pub jitter_p95_mm: Option<f64>,
}

/// The figures of both sides, and their agreement.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QualitySummary {
    /// Each hand's figures (`left`, `right`).
    #[serde(flatten)]
    pub sides: PerSide<SideSummary>,
    /// |mean_left − mean_right| per bone (mm), where both sides have fits.
    pub left_right_bone_diff_mm: Option<[f64; NUM_BONES]>,
    /// The largest of them.
    pub left_right_bone_diff_max_mm: Option<f64>,
}

impl QualityReport {
    /// Adds one hand's fit of frame `frame`: its keypoints (m), whether it was reported lost, and
    /// its per-frame figures (`None` where the fit could not be rendered against the frame).
    pub fn add(
        &mut self,
        frame: u64,
        side: Side,
        keypoints: &[[f64; 3]; NUM_KEYPOINTS],
        lost: bool,
        q: Option<&HandFrameQuality>,
    ) {
        let t = &mut self.sides[side];
        t.fits += 1;
        if lost || keypoints.iter().flatten().any(|c| !c.is_finite()) {
            t.lost += u64::from(lost);
            return;
        }
        let mut lengths = [0.0; NUM_BONES];
        for (b, (p, k)) in bones().enumerate() {
            lengths[b] = 1000.0 * norm(sub(keypoints[k], keypoints[p]));
        }
        t.bones.push(lengths);
        // Only a run of consecutive frames measures acceleration.
        t.recent.retain(|(f, _)| frame > *f && frame - f <= 2);
        if let [(f0, k0), (f1, k1)] = t.recent.as_slice()
            && frame - f1 == 1
            && f1 - f0 == 1
        {
            for j in 0..NUM_KEYPOINTS {
                let a = [0, 1, 2].map(|c| keypoints[j][c] - 2.0 * k1[j][c] + k0[j][c]);
                t.jitter.push(1000.0 * norm(a));
            }
        }
        t.recent.push((frame, *keypoints));
        if t.recent.len() > 2 {
            t.recent.remove(0);
        }
        if let Some(q) = q {
            t.residuals.extend(q.depth_residual_mm);
            t.biases.extend(q.depth_bias_mm);
            t.fit_covers_mask.extend(q.fit_covers_mask);
            t.mask_covers_fit.extend(q.mask_covers_fit);
        }
    }

    /// The figures so far.
    pub fn summary(&self) -> QualitySummary {
        let s = PerSide::from_fn(|side| summarize(&self.sides[side]));
        let diff = match (s.left.bone_mean_mm, s.right.bone_mean_mm) {
            (Some(l), Some(r)) => Some(std::array::from_fn(|b| (l[b] - r[b]).abs())),
            _ => None,
        };
        QualitySummary {
            left_right_bone_diff_max_mm: diff
                .map(|d: [f64; NUM_BONES]| d.iter().copied().fold(0.0, f64::max)),
            left_right_bone_diff_mm: diff,
            sides: s,
        }
    }
}

fn summarize(t: &SideTrack) -> SideSummary {
    let n = t.bones.len() as f64;
    let (mean, std) = if t.bones.is_empty() {
        (None, None)
    } else {
        let mean: [f64; NUM_BONES] = std::array::from_fn(|b| t.bones.iter().map(|l| l[b]).sum::<f64>() / n);
        let std = std::array::from_fn(|b| {
            (t.bones.iter().map(|l| (l[b] - mean[b]).powi(2)).sum::<f64>() / n).sqrt()
        });
        (Some(mean), Some(std))
    };
    SideSummary {
        fits: t.fits,
        lost_share: (t.fits > 0).then(|| t.lost as f64 / t.fits as f64),
        depth_residual_mm: median(&mut t.residuals.clone()),
        depth_bias_mm: median(&mut t.biases.clone()),
        fit_covers_mask: median(&mut t.fit_covers_mask.clone()),
        mask_covers_fit: median(&mut t.mask_covers_fit.clone()),
        bone_mean_mm: mean,
        bone_std_max_mm: std.map(|s: [f64; NUM_BONES]| s.iter().copied().fold(0.0, f64::max)),
        bone_std_mm: std,
        jitter_median_mm: median(&mut t.jitter.clone()),
        jitter_p95_mm: quantile(&mut t.jitter.clone(), 0.95),
    }
}

/// The median (the upper one of an even count); `None` when empty.
fn median(v: &mut [f64]) -> Option<f64> {
    quantile(v, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sharpy_geometry::{Intrinsics, RasterOptions, Rasterizer};

    fn intrinsics() -> Intrinsics {
        Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 32.0,
            cy: 32.0,
            width: 64,
            height: 64,
        }
    }

    /// A square facing the camera at depth `z` (m), covering pixels 16..48 × 16..48.
    fn square(z: f32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let h = 16.0 * z / 100.0;
        (
            vec![[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    #[test]
    fn a_fit_on_the_observed_surface_has_no_residual_and_one_behind_has_its_offset() {
        let mut raster = Rasterizer::new(RasterOptions::default());
        let depth = Image::new(64, 64, 500u16);
        let (v, t) = square(0.5);
        let q = hand_frame_quality(raster.render(&v, &t, &intrinsics()).unwrap(), &depth, None);
        assert_eq!(q.depth_residual_mm, Some(0.0));
        assert!(q.fit_pixels > 900 && q.depth_pixels == q.fit_pixels, "{q:?}");
        let (v, t) = square(0.52);
        let q = hand_frame_quality(raster.render(&v, &t, &intrinsics()).unwrap(), &depth, None);
        assert!((q.depth_bias_mm.unwrap() - 20.0).abs() < 1e-3, "{q:?}");
        assert!((q.depth_residual_mm.unwrap() - 20.0).abs() < 1e-3);
        assert_eq!(q.fit_covers_mask, None);
    }

    #[test]
    fn silhouette_agreement_counts_the_overlap_both_ways() {
        let mut raster = Rasterizer::new(RasterOptions::default());
        let mut depth = Image::new(64, 64, 0u16);
        // Depth measured only on the left half: the residual's support shrinks, not the overlap.
        for y in 0..64 {
            for x in 0..32 {
                depth.set(x, y, 500);
            }
        }
        let (v, t) = square(0.5);
        let fit = raster.render(&v, &t, &intrinsics()).unwrap();
        let fit_pixels = fit.covered().count() as u32;
        // The mask: a 16 × 32 box at (16, 16), half the square.
        let mask = Image::new(16, 32, 255u8);
        let q = hand_frame_quality(
            fit,
            &depth,
            Some(MaskInImage {
                mask: &mask,
                origin: [16, 16],
            }),
        );
        assert_eq!(q.mask_pixels, 512);
        assert_eq!(q.fit_pixels, fit_pixels);
        let covers = q.fit_covers_mask.unwrap();
        assert!(covers > 0.95, "{q:?}");
        assert!((q.mask_covers_fit.unwrap() - 0.5).abs() < 0.05, "{q:?}");
        assert!(q.depth_pixels > 0 && q.depth_pixels <= 512);
    }

    fn hand_at(offset: [f64; 3], scale: f64) -> [[f64; 3]; NUM_KEYPOINTS] {
        std::array::from_fn(|k| {
            let f = k as f64;
            [
                offset[0] + scale * 0.01 * f,
                offset[1] + scale * 0.003 * f * f,
                offset[2] + 0.4,
            ]
        })
    }

    #[test]
    fn a_steady_rigid_hand_has_no_spread_and_no_jitter() {
        let mut r = QualityReport::default();
        for f in 0..5 {
            // Constant velocity: zero acceleration.
            r.add(
                f,
                Side::Left,
                &hand_at([0.01 * f as f64, 0.0, 0.0], 1.0),
                false,
                None,
            );
            r.add(f, Side::Right, &hand_at([0.0, 0.0, 0.0], 1.0), false, None);
        }
        let s = r.summary().sides;
        assert!(s.left.bone_std_max_mm.unwrap() < 1e-9);
        assert!(s.left.jitter_median_mm.unwrap() < 1e-9);
        assert!(r.summary().left_right_bone_diff_max_mm.unwrap() < 1e-9);
        assert_eq!(s.left.lost_share, Some(0.0));
        assert_eq!(s.left.fits, 5);
    }

    #[test]
    fn a_growing_hand_spreads_a_shaking_one_jitters_and_lost_fits_count_apart() {
        let mut r = QualityReport::default();
        for f in 0..6u64 {
            let shake = if f % 2 == 0 { 0.002 } else { -0.002 };
            r.add(
                f,
                Side::Right,
                &hand_at([shake, 0.0, 0.0], 1.0 + 0.1 * f as f64),
                false,
                None,
            );
        }
        r.add(6, Side::Right, &hand_at([0.0; 3], 1.0), true, None);
        r.add(0, Side::Left, &hand_at([0.0; 3], 1.2), false, None);
        let s = r.summary().sides;
        assert!(s.right.bone_std_max_mm.unwrap() > 1.0);
        // ±2 mm alternating: every acceleration of the wrist is 8 mm per frame².
        assert!(s.right.jitter_median_mm.unwrap() > 7.0, "{:?}", s.right);
        assert!((s.right.lost_share.unwrap() - 1.0 / 7.0).abs() < 1e-12);
        assert!(r.summary().left_right_bone_diff_max_mm.unwrap() > 1.0);
        // One frame alone gives no acceleration.
        assert_eq!(s.left.jitter_median_mm, None);
    }

    #[test]
    fn a_gap_in_the_frames_breaks_the_jitter_run() {
        let mut r = QualityReport::default();
        for f in [0u64, 1, 3, 4, 6] {
            r.add(f, Side::Left, &hand_at([0.0; 3], 1.0), false, None);
        }
        assert_eq!(r.summary().sides.left.jitter_median_mm, None);
    }
}
