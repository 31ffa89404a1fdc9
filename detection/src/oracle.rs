//! The `oracle` detector: box, side, mask M and correspondence image F per hand straight from a
//! synthetic frame's ground truth, optionally spoilt the way a network errs (paper §3.1 stand-in).
//!
//! Corruptions, applied in this order on a working crop around each hand, all drawn from a random
//! stream seeded by (`seed`, frame index, hand), so a run is reproducible bit for bit:
//! 1. `mislabel`: in each finger (segments 1–3), a contiguous patch of that fraction of its pixels
//!    gets the hue of a neighbouring finger (saturation and value kept), so d(F) says "neighbour";
//! 2. `dropout`: that fraction of the hand's pixels is removed, as `dropout_blobs` round holes;
//! 3. `smooth` and `smooth_scale`: F is low-passed inside the mask, the mask itself kept — a
//!    Gaussian of σ = `smooth` px, then an average-pool to 1/`smooth_scale` resolution (blocks on
//!    the frame grid) and a bilinear upsample back, as a network head predicting at low resolution
//!    does. Both are mask-normalised (Σ w·M·F / Σ w·M), so no background colour bleeds in, but
//!    where fingers touch or lie within a few σ of each other F blends their colours: the hues
//!    between two fingers' bins that make plain nearest-neighbour matching err (paper §3.2);
//! 4. `edge_blur`: mask and F are box-blurred with that radius (px), so silhouettes turn soft and F
//!    bleeds onto the background a little, as a network's upsampled output does;
//! 5. `false_pixels`: that fraction (of the hand's pixels) of spurious mask pixels, as blobs within
//!    `false_margin` px outside the hand, with uniformly random F;
//! 6. `f_noise`: Gaussian noise of that σ on every channel of F, clamped to [0, 1].

use sharpy_geometry::Image;
use sharpy_hand::segments::{NUM_FINGERS, label_finger, label_segment};
use sharpy_hand::{CorrespondenceSpace, PerSide, Side};
use sharpy_messages::{BBox, DetectedHand, Frame};
use sharpy_rng::SplitMix64;

/// The corruption settings (the default corrupts nothing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corruption {
    /// σ of the Gaussian noise on each channel of F.
    pub f_noise: f32,
    /// Box-blur radius (px) of mask and F at silhouettes.
    pub edge_blur: f32,
    /// σ (px) of the mask-normalised Gaussian low-pass of F inside the mask; 0 = off.
    pub smooth: f32,
    /// Resolution divisor of F's average-pool + bilinear upsample inside the mask; 0 or 1 = off.
    pub smooth_scale: u32,
    /// Fraction of each finger's pixels given a neighbour finger's hue.
    pub mislabel: f32,
    /// Fraction of the hand's pixels dropped.
    pub dropout: f32,
    /// Number of holes the dropped pixels form.
    pub dropout_blobs: u32,
    /// Spurious mask pixels, as a fraction of the hand's pixels.
    pub false_pixels: f32,
    /// How far outside the hand (px) spurious pixels may lie.
    pub false_margin: u32,
    /// Seed of the random stream.
    pub seed: u64,
}

impl Default for Corruption {
    fn default() -> Self {
        Corruption {
            f_noise: 0.0,
            edge_blur: 0.0,
            smooth: 0.0,
            smooth_scale: 1,
            mislabel: 0.0,
            dropout: 0.0,
            dropout_blobs: 3,
            false_pixels: 0.0,
            false_margin: 12,
            seed: 0,
        }
    }
}

/// The corruption stream of one hand in one frame: splitmix64 seeded from (seed, frame, hand).
pub fn corruption_rng(seed: u64, frame: u64, hand: u64) -> SplitMix64 {
    let mut r = SplitMix64(seed ^ 0x9E37_79B9_7F4A_7C15);
    r.0 ^= r
        .next_u64()
        .wrapping_add(frame.wrapping_mul(0xD1B5_4A32_D192_ED03));
    r.0 ^= r
        .next_u64()
        .wrapping_add(hand.wrapping_mul(0x8CB9_2BA7_2F3D_8DD7));
    r
}

/// A hand's working crop: mask weight in [0, 1] and F, at `x0, y0` in the frame.
struct Crop {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
    mask: Vec<f32>,
    f: Vec<[f32; 3]>,
}

/// The detections of one frame from its ground truth (no ground truth, or no visible hand: none).
pub fn detect(
    frame: &Frame,
    spaces: &PerSide<CorrespondenceSpace>,
    c: &Corruption,
    min_pixels: u32,
) -> Vec<DetectedHand> {
    let Some(gt) = &frame.ground_truth else {
        return Vec::new();
    };
    let (Some(index), Some(corr)) = (&gt.hand_index, &gt.correspondence) else {
        return Vec::new();
    };
    let (w, h) = index.size();
    if corr.size() != (w, h) {
        return Vec::new();
    }
    let mut out = Vec::new();
    for (k, truth) in gt.hands.iter().enumerate() {
        let id = (k + 1) as u8;
        let Some(bbox) = bounds(index, |v| v == id) else {
            continue;
        };
        let count = index.data().iter().filter(|&&v| v == id).count() as u32;
        if count < min_pixels.max(1) {
            continue;
        }
        let mut rng = corruption_rng(c.seed, frame.index, k as u64);
        let margin =
            (c.edge_blur.ceil() as u32).max(if c.false_pixels > 0.0 { c.false_margin } else { 0 }) + 2;
        let b = bbox.padded(margin, w, h);
        let mut crop = Crop {
            x0: b.x0,
            y0: b.y0,
            w: b.width(),
            h: b.height(),
            mask: Vec::new(),
            f: Vec::new(),
        };
        for y in b.y0..b.y1 {
            for x in b.x0..b.x1 {
                let on = index.get(x, y) == Some(&id);
                crop.mask.push(if on { 1.0 } else { 0.0 });
                crop.f.push(if on {
                    corr.get(x, y).copied().unwrap_or([0.0; 3])
                } else {
                    [0.0; 3]
                });
            }
        }
        if c.mislabel > 0.0 {
            mislabel(&mut crop, &spaces[truth.side], c.mislabel, &mut rng);
        }
        if c.dropout > 0.0 {
            dropout(&mut crop, c.dropout, c.dropout_blobs.max(1), &mut rng);
        }
        if c.smooth > 0.0 {
            smooth(&mut crop, c.smooth);
        }
        if c.smooth_scale > 1 {
            rescale(&mut crop, c.smooth_scale);
        }
        if c.edge_blur > 0.0 {
            blur(&mut crop, c.edge_blur.ceil() as u32);
        }
        if c.false_pixels > 0.0 {
            false_pixels(&mut crop, c.false_pixels, c.false_margin.max(1), &mut rng);
        }
        if c.f_noise > 0.0 {
            for (m, f) in crop.mask.iter().zip(crop.f.iter_mut()) {
                if *m > 0.0 {
                    for ch in f.iter_mut() {
                        *ch = (*ch + c.f_noise * rng.normal_f32()).clamp(0.0, 1.0);
                    }
                }
            }
        }
        if let Some(det) = finish(&crop, truth.side) {
            out.push(det);
        }
    }
    out.sort_by_key(|d| d.side);
    out
}

/// Tight box of the pixels where `pred` holds.
fn bounds(img: &Image<u8>, pred: impl Fn(u8) -> bool) -> Option<BBox> {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, &v) in img.pixels() {
        if pred(v) {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x + 1);
            y1 = y1.max(y + 1);
        }
    }
    (x1 > x0).then_some(BBox { x0, y0, x1, y1 })
}

/// Indices of the `n` pixels of `pool` nearest (squared pixel distance, ties by index) to `seed`.
fn nearest_patch(crop: &Crop, pool: &[usize], seed: usize, n: usize) -> Vec<usize> {
    let (sx, sy) = ((seed as u32 % crop.w) as i64, (seed as u32 / crop.w) as i64);
    let mut d: Vec<(i64, usize)> = pool
        .iter()
        .map(|&i| {
            let (x, y) = ((i as u32 % crop.w) as i64, (i as u32 / crop.w) as i64);
            ((x - sx).pow(2) + (y - sy).pow(2), i)
        })
        .collect();
    let n = n.min(d.len());
    if n < d.len() {
        d.select_nth_unstable(n);
    }
    d.truncate(n);
    d.into_iter().map(|(_, i)| i).collect()
}

/// Step 1: per finger, a patch of `frac` of its pixels takes a neighbour finger's hue.
fn mislabel(crop: &mut Crop, space: &CorrespondenceSpace, frac: f32, rng: &mut SplitMix64) {
    let mut by_finger: Vec<Vec<usize>> = vec![Vec::new(); NUM_FINGERS];
    for (i, (m, f)) in crop.mask.iter().zip(&crop.f).enumerate() {
        let l = space.label_of(*f);
        if *m > 0.0 && label_segment(l) > 0 {
            by_finger[label_finger(l)].push(i);
        }
    }
    let hue_lo = |g: usize| if g == 0 { 0.0 } else { space.hue_bounds[g - 1] };
    let hue_hi = |g: usize| {
        if g + 1 == NUM_FINGERS {
            1.0
        } else {
            space.hue_bounds[g]
        }
    };
    for (finger, pool) in by_finger.iter().enumerate() {
        let n = (frac * pool.len() as f32).round() as usize;
        if n == 0 || pool.is_empty() {
            continue;
        }
        let to = match finger {
            0 => 1,
            f if f + 1 == NUM_FINGERS => f - 1,
            f if rng.uniform_f32() < 0.5 => f - 1,
            f => f + 1,
        };
        let seed = pool[rng.index(pool.len())];
        let shift = space.finger_hues[to] - space.finger_hues[finger];
        // Keep the new hue strictly inside the neighbour's bin, away from its edges.
        let (lo, hi) = (hue_lo(to), hue_hi(to));
        let pad = 0.05 * (hi - lo);
        for i in nearest_patch(crop, pool, seed, n) {
            let hue = (crop.f[i][0] as f64 + shift).clamp(lo + pad, hi - pad);
            crop.f[i][0] = hue as f32;
        }
    }
}

/// Step 2: drop `frac` of the hand's pixels as `blobs` round holes.
fn dropout(crop: &mut Crop, frac: f32, blobs: u32, rng: &mut SplitMix64) {
    let pool: Vec<usize> = (0..crop.mask.len()).filter(|&i| crop.mask[i] > 0.0).collect();
    let total = (frac * pool.len() as f32).round() as usize;
    let mut removed = 0;
    for b in 0..blobs as usize {
        let left: Vec<usize> = pool.iter().copied().filter(|&i| crop.mask[i] > 0.0).collect();
        let n = ((total * (b + 1)) / blobs as usize).saturating_sub(removed);
        if left.is_empty() || n == 0 {
            continue;
        }
        let seed = left[rng.index(left.len())];
        for i in nearest_patch(crop, &left, seed, n) {
            crop.mask[i] = 0.0;
            crop.f[i] = [0.0; 3];
            removed += 1;
        }
    }
}

/// Separable box blur of the mask and of F·M, F renormalised by the blurred mask.
fn blur(crop: &mut Crop, r: u32) {
    let kernel = vec![1.0f32; 2 * r as usize + 1];
    let out = convolve_separable(&weighted(crop), crop.w as usize, crop.h as usize, &kernel, true);
    for (i, o) in out.iter().enumerate() {
        let m = o[3];
        crop.mask[i] = m;
        crop.f[i] = if m > 1e-6 {
            [o[0] / m, o[1] / m, o[2] / m]
        } else {
            [0.0; 3]
        };
    }
}

/// Step 3a: F ← G_σ ∗ (M·F) / G_σ ∗ M on the mask's pixels (separable, truncated at 3σ); the
/// mask is kept.
fn smooth(crop: &mut Crop, sigma: f32) {
    let r = (3.0 * sigma).ceil().max(1.0) as i64;
    let kernel: Vec<f32> = (-r..=r)
        .map(|d| (-0.5 * (d as f32 / sigma).powi(2)).exp())
        .collect();
    let out = convolve_separable(&weighted(crop), crop.w as usize, crop.h as usize, &kernel, false);
    normalise_on_mask(crop, &out);
}

/// Step 3b: F average-pooled over `s`×`s` blocks of the frame grid (mask-weighted) and upsampled
/// bilinearly (pixel centres, as `align_corners = false`), normalised by the pooled mask the same
/// way; the mask is kept.
fn rescale(crop: &mut Crop, s: u32) {
    let s = s as i64;
    let (x0, y0) = (crop.x0 as i64, crop.y0 as i64);
    let (w, h) = (crop.w as i64, crop.h as i64);
    // Low-resolution blocks covering the crop, indexed from (bx0, by0).
    let (bx0, by0) = (x0.div_euclid(s), y0.div_euclid(s));
    let bw = (x0 + w - 1).div_euclid(s) - bx0 + 1;
    let bh = (y0 + h - 1).div_euclid(s) - by0 + 1;
    let src = weighted(crop);
    let mut low = vec![[0.0f32; 4]; (bw * bh) as usize];
    for y in 0..h {
        for x in 0..w {
            let b = ((y0 + y).div_euclid(s) - by0) * bw + (x0 + x).div_euclid(s) - bx0;
            let v = src[(y * w + x) as usize];
            for c in 0..4 {
                low[b as usize][c] += v[c];
            }
        }
    }
    // Blocks cut by the crop edge hold only the pixels inside it; those outside have M = 0, so the
    // sums are already the full blocks' sums.
    let area = (s * s) as f32;
    for v in &mut low {
        *v = v.map(|a| a / area);
    }
    let at = |bx: i64, by: i64| -> [f32; 4] {
        let (bx, by) = (bx.clamp(0, bw - 1), by.clamp(0, bh - 1));
        low[(by * bw + bx) as usize]
    };
    let mut out = vec![[0.0f32; 4]; src.len()];
    for y in 0..h {
        for x in 0..w {
            // The pixel centre in block coordinates (block centres at integers).
            let fx = ((x0 + x) as f32 + 0.5) / s as f32 - 0.5 - bx0 as f32;
            let fy = ((y0 + y) as f32 + 0.5) / s as f32 - 0.5 - by0 as f32;
            let (ix, iy) = (fx.floor() as i64, fy.floor() as i64);
            let (tx, ty) = (fx - ix as f32, fy - iy as f32);
            let (a, b, c, d) = (at(ix, iy), at(ix + 1, iy), at(ix, iy + 1), at(ix + 1, iy + 1));
            let o = &mut out[(y * w + x) as usize];
            for k in 0..4 {
                o[k] = (1.0 - ty) * ((1.0 - tx) * a[k] + tx * b[k]) + ty * ((1.0 - tx) * c[k] + tx * d[k]);
            }
        }
    }
    normalise_on_mask(crop, &out);
}

/// The separable convolution both blurs share (`edge_blur`'s box, `smooth`'s Gaussian): rows,
/// then columns, of the `w`×`h` image `src` with the odd-length, centred `kernel`; taps outside
/// the crop are skipped, and with `per_tap` each sum is divided by its count of in-bounds taps.
fn convolve_separable(src: &[[f32; 4]], w: usize, h: usize, kernel: &[f32], per_tap: bool) -> Vec<[f32; 4]> {
    let r = (kernel.len() / 2) as i64;
    let pass = |src: &[[f32; 4]], horizontal: bool| -> Vec<[f32; 4]> {
        let mut dst = vec![[0.0; 4]; src.len()];
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0.0f32; 4];
                let mut n = 0.0f32;
                for (k, d) in (-r..=r).enumerate() {
                    let (xx, yy) = if horizontal {
                        (x as i64 + d, y as i64)
                    } else {
                        (x as i64, y as i64 + d)
                    };
                    // Outside the crop the mask is zero: nothing to add.
                    if xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 {
                        continue;
                    }
                    let s = src[yy as usize * w + xx as usize];
                    for c in 0..4 {
                        acc[c] += kernel[k] * s[c];
                    }
                    n += 1.0;
                }
                dst[y * w + x] = if per_tap { acc.map(|a| a / n.max(1.0)) } else { acc };
            }
        }
        dst
    };
    pass(&pass(src, true), false)
}

/// Per pixel [M·F, M].
fn weighted(crop: &Crop) -> Vec<[f32; 4]> {
    crop.mask
        .iter()
        .zip(&crop.f)
        .map(|(&m, f)| [f[0] * m, f[1] * m, f[2] * m, m])
        .collect()
}

/// F ← filtered (M·F) / filtered M on the mask's pixels (left as they were where the filtered
/// mask vanishes), clamped to [0, 1].
fn normalise_on_mask(crop: &mut Crop, filtered: &[[f32; 4]]) {
    for ((m, f), o) in crop.mask.iter().zip(crop.f.iter_mut()).zip(filtered) {
        if *m > 0.0 && o[3] > 1e-6 {
            *f = [0, 1, 2].map(|c| (o[c] / o[3]).clamp(0.0, 1.0));
        }
    }
}

/// Step 5: spurious blobs within `margin` px outside the hand, with random F.
fn false_pixels(crop: &mut Crop, frac: f32, margin: u32, rng: &mut SplitMix64) {
    let hand = crop.mask.iter().filter(|&&m| m > 0.0).count();
    let total = (frac * hand as f32).round() as usize;
    if total == 0 {
        return;
    }
    // The band: off-hand pixels within `margin` (chessboard distance) of the hand.
    let (w, h) = (crop.w as i64, crop.h as i64);
    let m = margin as i64;
    let on = |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && crop.mask[(y * w + x) as usize] > 0.0;
    let mut near_x = vec![false; crop.mask.len()];
    for y in 0..h {
        for x in 0..w {
            near_x[(y * w + x) as usize] = (-m..=m).any(|d| on(x + d, y));
        }
    }
    let band: Vec<usize> = (0..crop.mask.len())
        .filter(|&i| crop.mask[i] == 0.0)
        .filter(|&i| {
            let (x, y) = (i as i64 % w, i as i64 / w);
            (-m..=m).any(|d| y + d >= 0 && y + d < h && near_x[((y + d) * w + x) as usize])
        })
        .collect();
    if band.is_empty() {
        return;
    }
    let blobs = 3usize;
    for b in 0..blobs {
        let n = total * (b + 1) / blobs - total * b / blobs;
        let seed = band[rng.index(band.len())];
        for i in nearest_patch(crop, &band, seed, n) {
            crop.mask[i] = 1.0;
            crop.f[i] = [rng.uniform_f32(), rng.uniform_f32(), rng.uniform_f32()];
        }
    }
}

/// The detection: the crop cut to its non-zero mask, mask quantised to 0..255.
fn finish(crop: &Crop, side: Side) -> Option<DetectedHand> {
    let mask = Image::from_vec(
        crop.w,
        crop.h,
        crop.mask
            .iter()
            .map(|&m| (m.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect(),
    )
    .ok()?;
    let b = bounds(&mask, |v| v > 0)?;
    let full = BBox {
        x0: b.x0 + crop.x0,
        y0: b.y0 + crop.y0,
        x1: b.x1 + crop.x0,
        y1: b.y1 + crop.y0,
    };
    let cut_mask = Image::from_fn(b.width(), b.height(), |x, y| {
        mask.get(x + b.x0, y + b.y0).copied().unwrap_or(0)
    });
    let cut_f = Image::from_fn(b.width(), b.height(), |x, y| {
        let i = ((y + b.y0) * crop.w + x + b.x0) as usize;
        match (cut_mask.get(x, y), crop.f.get(i)) {
            (Some(&m), Some(&f)) if m > 0 => f,
            _ => [0.0; 3],
        }
    });
    Some(DetectedHand {
        side,
        score: 1.0,
        bbox: full,
        mask: cut_mask,
        correspondence: cut_f,
        detector: None,
        landmarks: None,
    })
}
