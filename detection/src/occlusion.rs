//! Network-like mistakes for the `oracle` detector that follow what is hidden: a whole finger
//! labelled as its neighbour, and hidden surfaces bleeding over their occluders.
//!
//! **Finger swap** (`swap_finger`, `swap_as`, `swap_first`, `swap_last`) — the "corrupted oracle
//! mislabelling a finger" the uncertainty test is measured on.
//! A network that confuses two fingers does so for the whole finger and for many frames in a row
//! (the same pose looks the same), unlike the oracle's per-frame `mislabel` patches. Here every
//! pixel of finger `swap_finger`'s three segments (its palm region kept) gets the hue of finger
//! `swap_as`, saturation and value kept, so d(F) gives the same segment of the other finger: the
//! swapped finger has no correspondences at all although it is in view, and the other one is
//! "over-saturated with mispredicted correspondences" (paper §5).
//!
//! **Occlusion bleed** (`occlusion_bleed` px): a network's mask and F do not stop sharply where a
//! surface disappears behind another; they run on over the occluder, with the F of the hidden side
//! (extrapolated from its nearest visible pixel). Here a pixel takes the mask and the F of the
//! nearest hand pixel within that radius whose measured depth is at least 1 cm farther, when the
//! pixel is not the hand's (the ball, the forearm, another hand in front) or belongs to another
//! finger (a finger in front of the others). Those pixels pair the hidden finger's vertices with
//! the occluder's surface, so the fit pulls the hidden finger towards it — the drift of partly
//! hidden fingers the paper's patient data show.
//!
//! Both are applied to the finished detections, after the oracle's other corruptions: bleed first
//! (it needs the true finger colours), then the swap.

use sharpy_geometry::Image;
use sharpy_hand::segments::{FINGER_NAMES, NUM_FINGERS, label_finger, label_segment};
use sharpy_hand::{CorrespondenceSpace, PerSide};
use sharpy_messages::{BBox, DetectedHand, Frame};

/// Values of `swap_finger`.
pub const SWAP_FINGERS: &[&str] = &["none", "thumb", "index", "middle", "ring", "pinky"];
/// Values of `swap_as`.
pub const SWAP_AS: &[&str] = &["neighbour", "thumb", "index", "middle", "ring", "pinky"];

/// Why a finger swap cannot be set up.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OcclusionError {
    /// A finger name that is none of [`FINGER_NAMES`].
    #[error("unknown finger {name:?}")]
    UnknownFinger {
        /// The setting that named it (`swap_finger` or `swap_as`).
        field: &'static str,
        /// The name given.
        name: String,
    },
    /// `swap_as` names the swapped finger itself.
    #[error("{name} is swap_finger itself; name another finger")]
    SwapAsItself {
        /// The finger named twice.
        name: String,
    },
}

impl OcclusionError {
    /// The setting the error is about (`swap_finger` or `swap_as`).
    pub fn field(&self) -> &'static str {
        match self {
            Self::UnknownFinger { field, .. } => field,
            Self::SwapAsItself { .. } => "swap_as",
        }
    }
}

/// Both mistakes, as configured on an oracle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Occlusion {
    /// The finger swap.
    pub swap: FingerSwap,
    /// Radius (px) of the occlusion bleed; 0 = off.
    pub bleed: u32,
}

impl Occlusion {
    /// Applies them to a frame's detections (each with its side's space).
    pub fn apply(&self, frame: &Frame, hands: &mut [DetectedHand], spaces: &PerSide<CorrespondenceSpace>) {
        if self.bleed > 0 {
            for det in hands.iter_mut() {
                let space = &spaces[det.side];
                bleed(det, space, &frame.depth, self.bleed, BLEED_DEPTH_GAP_MM);
            }
        }
        self.swap.apply(frame.index, hands, spaces);
    }
}

/// How much farther (mm) the hidden surface must be than the pixel it bleeds onto: a depth step,
/// not the slope of one surface.
pub const BLEED_DEPTH_GAP_MM: u16 = 10;

/// The occlusion bleed (see the module doc) on one detection, `depth` the frame's depth (mm, 0 =
/// none); returns how many pixels changed. The box grows by up to `radius` px.
pub fn bleed(
    det: &mut DetectedHand,
    space: &CorrespondenceSpace,
    depth: &Image<u16>,
    radius: u32,
    gap_mm: u16,
) -> usize {
    let (fw, fh) = depth.size();
    let b = det.bbox.padded(radius, fw, fh);
    let (w, h) = (b.width() as i64, b.height() as i64);
    let at = |x: i64, y: i64| (y * w + x) as usize;
    // The detection on the padded box: hand flag, F, finger (from d(F)) and depth per pixel.
    let n = (w * h) as usize;
    let (mut hand, mut f, mut finger, mut z) = (
        vec![false; n],
        vec![[0.0f32; 3]; n],
        vec![0usize; n],
        vec![0u16; n],
    );
    for y in 0..h {
        for x in 0..w {
            let (gx, gy) = (b.x0 + x as u32, b.y0 + y as u32);
            let i = at(x, y);
            z[i] = depth.get(gx, gy).copied().unwrap_or(0);
            let (Some(lx), Some(ly)) = (gx.checked_sub(det.bbox.x0), gy.checked_sub(det.bbox.y0)) else {
                continue;
            };
            if let (Some(&m), Some(&c)) = (det.mask.get(lx, ly), det.correspondence.get(lx, ly))
                && m >= 128
            {
                hand[i] = true;
                f[i] = c;
                finger[i] = label_finger(space.label_of(c));
            }
        }
    }
    let r = radius as i64;
    let mut out: Vec<Option<[f32; 3]>> = vec![None; n];
    for y in 0..h {
        for x in 0..w {
            let i = at(x, y);
            if z[i] == 0 {
                continue;
            }
            // The nearest hand pixel behind a depth step, of another finger when this one is the
            // hand's (first in scan order among equals).
            let mut best: Option<(i64, usize)> = None;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (qx, qy) = (x + dx, y + dy);
                    let d2 = dx * dx + dy * dy;
                    if qx < 0 || qy < 0 || qx >= w || qy >= h || d2 > r * r || d2 == 0 {
                        continue;
                    }
                    let q = at(qx, qy);
                    if !hand[q] || z[q] == 0 || z[q] < z[i].saturating_add(gap_mm) {
                        continue;
                    }
                    if hand[i] && finger[q] == finger[i] {
                        continue;
                    }
                    if best.is_none_or(|(bd, _)| d2 < bd) {
                        best = Some((d2, q));
                    }
                }
            }
            out[i] = best.map(|(_, q)| f[q]);
        }
    }
    let changed = out.iter().filter(|o| o.is_some()).count();
    if changed == 0 {
        return 0;
    }
    // Bled pixels are full mask with the hidden side's F; the others keep the detection's values
    // (soft mask values included), zero outside its box.
    let old = |x: u32, y: u32| {
        let (lx, ly) = (
            (b.x0 + x).checked_sub(det.bbox.x0)?,
            (b.y0 + y).checked_sub(det.bbox.y0)?,
        );
        Some((*det.mask.get(lx, ly)?, *det.correspondence.get(lx, ly)?))
    };
    let mask = Image::from_fn(b.width(), b.height(), |x, y| match out[at(x as i64, y as i64)] {
        Some(_) => 255,
        None => old(x, y).map_or(0, |o| o.0),
    });
    let corr = Image::from_fn(b.width(), b.height(), |x, y| match out[at(x as i64, y as i64)] {
        Some(c) => c,
        None => old(x, y).map_or([0.0; 3], |o| o.1),
    });
    // Cut to the mask again, as the oracle's detections are.
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, &m) in mask.pixels() {
        if m > 0 {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
        }
    }
    if x1 <= x0 {
        return 0;
    }
    det.bbox = BBox {
        x0: b.x0 + x0,
        y0: b.y0 + y0,
        x1: b.x0 + x1,
        y1: b.y0 + y1,
    };
    det.mask = Image::from_fn(x1 - x0, y1 - y0, |x, y| {
        mask.get(x + x0, y + y0).copied().unwrap_or(0)
    });
    det.correspondence = Image::from_fn(x1 - x0, y1 - y0, |x, y| {
        corr.get(x + x0, y + y0).copied().unwrap_or([0.0; 3])
    });
    changed
}

/// A finger taken for another over a range of frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct FingerSwap {
    /// The mislabelled finger (0 thumb … 4 pinky); `None`: off.
    pub finger: Option<usize>,
    /// The finger it is labelled as.
    pub to: usize,
    /// First frame.
    pub first: u64,
    /// Last frame (inclusive).
    pub last: u64,
}

/// The default "neighbour" of a finger: the next one towards the little finger, the ring finger for
/// the little finger.
pub fn neighbour(finger: usize) -> usize {
    if finger + 1 >= NUM_FINGERS {
        NUM_FINGERS.saturating_sub(2)
    } else {
        finger + 1
    }
}

fn finger_index(name: &str) -> Option<usize> {
    FINGER_NAMES.iter().position(|n| *n == name)
}

impl FingerSwap {
    /// The swap of the finger named `finger` ([`SWAP_FINGERS`]; "none" = off) for the one named
    /// `swap_as` ([`SWAP_AS`]; "neighbour" = [`neighbour`]) over frames `first..=last` (a negative
    /// `first` is 0, a negative `last` runs to the end).
    pub fn new(finger: &str, swap_as: &str, first: i64, last: i64) -> Result<Self, OcclusionError> {
        let unknown = |field, name: &str| OcclusionError::UnknownFinger {
            field,
            name: name.to_string(),
        };
        let finger = match finger {
            "none" => None,
            name => Some(finger_index(name).ok_or_else(|| unknown("swap_finger", name))?),
        };
        let to = match (finger, swap_as) {
            (None, _) => 0,
            (Some(f), "neighbour") => neighbour(f),
            (Some(f), name) => {
                let t = finger_index(name).ok_or_else(|| unknown("swap_as", name))?;
                if t == f {
                    return Err(OcclusionError::SwapAsItself {
                        name: name.to_string(),
                    });
                }
                t
            }
        };
        let first = first.max(0) as u64;
        let last = match last {
            l if l < 0 => u64::MAX,
            l => l as u64,
        };
        Ok(FingerSwap {
            finger,
            to,
            first,
            last,
        })
    }

    /// Whether the swap applies to frame `index`.
    pub fn active(&self, index: u64) -> bool {
        self.finger.is_some() && (self.first..=self.last).contains(&index)
    }

    /// Applies the swap to a frame's detections (each with its side's space).
    pub fn apply(&self, index: u64, hands: &mut [DetectedHand], spaces: &PerSide<CorrespondenceSpace>) {
        let Some(finger) = self.finger.filter(|_| self.active(index)) else {
            return;
        };
        for det in hands {
            swap_finger(det, &spaces[det.side], finger, self.to);
        }
    }
}

/// Gives every pixel of `from`'s finger segments (1–3) the hue of finger `to`, inside `to`'s hue
/// bin (5 % away from its edges, as the oracle's `mislabel`); returns how many pixels changed.
pub fn swap_finger(det: &mut DetectedHand, space: &CorrespondenceSpace, from: usize, to: usize) -> usize {
    if from >= NUM_FINGERS || to >= NUM_FINGERS || from == to {
        return 0;
    }
    let lo = if to == 0 { 0.0 } else { space.hue_bounds[to - 1] };
    let hi = if to + 1 == NUM_FINGERS {
        1.0
    } else {
        space.hue_bounds[to]
    };
    let pad = 0.05 * (hi - lo);
    let shift = space.finger_hues[to] - space.finger_hues[from];
    let mut changed = 0;
    for (m, f) in det.mask.data().iter().zip(det.correspondence.data_mut()) {
        if *m == 0 {
            continue;
        }
        let l = space.label_of(*f);
        if label_finger(l) == from && label_segment(l) > 0 {
            f[0] = (f[0] as f64 + shift).clamp(lo + pad, hi - pad) as f32;
            changed += 1;
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use sharpy_geometry::Image;
    use sharpy_hand::Side;
    use sharpy_hand::builtin::builtin_hand;
    use sharpy_hand::segments::label;
    use sharpy_messages::BBox;

    #[test]
    fn a_swapped_finger_reads_as_its_neighbour_segment_by_segment() {
        let space = CorrespondenceSpace::new(&builtin_hand(Side::Right)).expect("space");
        // One pixel per vertex colour, plus a background pixel (mask 0).
        let mut colors: Vec<[f32; 3]> = space.colors().to_vec();
        colors.push([0.0; 3]);
        let n = colors.len() as u32;
        let mut det = DetectedHand {
            side: Side::Right,
            score: 1.0,
            bbox: BBox {
                x0: 0,
                y0: 0,
                x1: n,
                y1: 1,
            },
            mask: Image::from_fn(n, 1, |x, _| if x + 1 == n { 0 } else { 255 }),
            correspondence: Image::from_vec(n, 1, colors.clone()).expect("image"),
            detector: None,
            landmarks: None,
        };
        let before: Vec<u8> = colors.iter().map(|c| space.label_of(*c)).collect();
        let ring = 3;
        let changed = swap_finger(&mut det, &space, ring, neighbour(ring));
        assert!(changed > 0);
        let (mut swapped, mut same_segment) = (0, 0);
        for (i, (&b, f)) in before.iter().zip(det.correspondence.data()).enumerate() {
            let a = space.label_of(*f);
            if i + 1 == n as usize {
                assert_eq!(*f, [0.0; 3], "background untouched");
            } else if label_finger(b) == ring && label_segment(b) > 0 {
                // The saturation bins are the target finger's own, so a pixel near a segment
                // boundary may change segment; the finger is always the neighbour.
                assert_eq!(label_finger(a), 4, "ring → pinky");
                swapped += 1;
                same_segment += usize::from(a == label(4, label_segment(b)));
            } else {
                assert_eq!(a, b, "other labels kept");
            }
        }
        assert_eq!(swapped, changed);
        assert!(
            same_segment * 10 >= swapped * 7,
            "{same_segment} of {swapped} keep their segment"
        );
    }

    #[test]
    fn hidden_colours_bleed_over_a_nearer_occluder_only() {
        let space = CorrespondenceSpace::new(&builtin_hand(Side::Right)).expect("space");
        let colour_of = |finger: usize| {
            let v = space.vertices_of(label(finger, 2))[0] as usize;
            space.colors()[v]
        };
        let (near, far) = (colour_of(1), colour_of(2));
        // 20×10 frame: columns 5..10 index finger at 400 mm, 10..15 middle finger behind it at
        // 430 mm; columns 0..5 an occluder at 380 mm (not hand), 15..20 background at 900 mm.
        let depth = Image::from_fn(20, 10, |x, _| match x {
            0..5 => 380,
            5..10 => 400,
            10..15 => 430,
            _ => 900,
        });
        let mut det = DetectedHand {
            side: Side::Right,
            score: 1.0,
            bbox: BBox {
                x0: 5,
                y0: 0,
                x1: 15,
                y1: 10,
            },
            mask: Image::new(10, 10, 255u8),
            correspondence: Image::from_fn(10, 10, |x, _| if x < 5 { near } else { far }),
            detector: None,
            landmarks: None,
        };
        let changed = bleed(&mut det, &space, &depth, 2, BLEED_DEPTH_GAP_MM);
        assert!(changed > 0);
        let at = |gx: u32| {
            let (m, f) = (
                det.mask.get(gx - det.bbox.x0, 5).copied(),
                det.correspondence.get(gx - det.bbox.x0, 5).copied(),
            );
            (gx >= det.bbox.x0 && gx < det.bbox.x1).then_some((m, f))
        };
        // The middle finger's F runs 2 px over the index finger in front of it.
        assert_eq!(at(8), Some((Some(255), Some(far))));
        assert_eq!(at(7), Some((Some(255), Some(near))), "3 px away: kept");
        // Over the occluder in front of the index finger, the index's F and mask run on 2 px.
        assert_eq!(det.bbox.x0, 3);
        assert_eq!(at(3), Some((Some(255), Some(near))));
        // Nothing runs onto the background behind the hand.
        assert_eq!(det.bbox.x1, 15);
    }

    #[test]
    fn the_swap_keeps_to_its_frames() {
        let s = FingerSwap {
            finger: Some(2),
            to: 1,
            first: 10,
            last: 20,
        };
        assert!(!s.active(9) && s.active(10) && s.active(20) && !s.active(21));
        assert!(!FingerSwap::default().active(0));
        assert_eq!(neighbour(0), 1);
        assert_eq!(neighbour(4), 3);
    }

    #[test]
    fn a_swap_is_set_up_from_finger_names() {
        let s = FingerSwap::new("ring", "neighbour", -3, -1).expect("swap");
        assert_eq!((s.finger, s.to, s.first, s.last), (Some(3), 4, 0, u64::MAX));
        assert_eq!(FingerSwap::new("none", "thumb", 5, 9).expect("off").finger, None);
        let err = FingerSwap::new("index", "index", 0, -1).unwrap_err();
        assert_eq!(err.field(), "swap_as");
        assert_eq!(
            err.to_string(),
            "index is swap_finger itself; name another finger"
        );
        let err = FingerSwap::new("toe", "neighbour", 0, -1).unwrap_err();
        assert_eq!(
            (err.field(), err.to_string().as_str()),
            ("swap_finger", "unknown finger \"toe\"")
        );
    }
}
