//! Whole-finger mistakes for the `oracle` detector: a finger labelled as its neighbour over a range
//! of frames — the "corrupted oracle mislabelling a finger" the uncertainty test is measured on.
//!
//! A network that confuses two fingers does so for the whole finger and for many frames in a row
//! (the same pose looks the same), unlike the oracle's per-frame `mislabel` patches. Here every
//! pixel of finger `swap_finger`'s three segments (its palm region kept) gets the hue of finger
//! `swap_as`, saturation and value kept, so d(F) gives the same segment of the other finger: the
//! swapped finger has no correspondences at all although it is in view, and the other one is
//! "over-saturated with mispredicted correspondences" (paper §5). Applied to the finished
//! detections, after the oracle's other corruptions.

use sharpy_hand::segments::{FINGER_NAMES, NUM_FINGERS, label_finger, label_segment};
use sharpy_hand::{CorrespondenceSpace, Side};
use sharpy_messages::DetectedHand;
use sharpy_runtime::{BuildError, NodeKind, ParamSpec, Params};

/// Values of `swap_finger`.
pub const SWAP_FINGERS: &[&str] = &["none", "thumb", "index", "middle", "ring", "pinky"];
/// Values of `swap_as`.
pub const SWAP_AS: &[&str] = &["neighbour", "thumb", "index", "middle", "ring", "pinky"];

/// The parameters of the swap, for the oracle kind.
pub fn params() -> [ParamSpec; 4] {
    [
        ParamSpec::choice(
            "swap_finger",
            "none",
            SWAP_FINGERS,
            "finger whose pixels (segments 1-3) are all labelled as finger swap_as, in frames swap_first..=swap_last",
        ),
        ParamSpec::choice(
            "swap_as",
            "neighbour",
            SWAP_AS,
            "the finger it is taken for; neighbour: thumb→index, index→middle, middle→ring, ring→pinky, pinky→ring",
        ),
        ParamSpec::int("swap_first", 0, 0, i64::MAX, "", "first frame of the swap"),
        ParamSpec::int(
            "swap_last",
            -1,
            -1,
            i64::MAX,
            "",
            "last frame of the swap (-1: to the end)",
        ),
    ]
}

/// Adds the swap's parameters to a kind (the oracle's), in a builder chain.
pub trait SwapParams {
    /// The kind with [`params`] added.
    fn swap_params(self) -> Self;
}

impl SwapParams for NodeKind {
    fn swap_params(self) -> Self {
        params().into_iter().fold(self, NodeKind::param)
    }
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
    /// The swap from the oracle's parameters (see [`params`]).
    pub fn from_params(p: &Params) -> Result<Self, BuildError> {
        let finger = match p.str("swap_finger")? {
            "none" => None,
            name => Some(
                finger_index(name)
                    .ok_or_else(|| BuildError::param("swap_finger", format!("unknown finger {name:?}")))?,
            ),
        };
        let to = match (finger, p.str("swap_as")?) {
            (None, _) => 0,
            (Some(f), "neighbour") => neighbour(f),
            (Some(f), name) => {
                let t = finger_index(name)
                    .ok_or_else(|| BuildError::param("swap_as", format!("unknown finger {name:?}")))?;
                if t == f {
                    return Err(BuildError::param(
                        "swap_as",
                        format!("{name} is swap_finger itself; name another finger"),
                    ));
                }
                t
            }
        };
        let first = p.i64("swap_first")?.max(0) as u64;
        let last = match p.i64("swap_last")? {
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
    pub fn apply(&self, index: u64, hands: &mut [DetectedHand], spaces: &[(Side, CorrespondenceSpace)]) {
        let Some(finger) = self.finger.filter(|_| self.active(index)) else {
            return;
        };
        for det in hands {
            if let Some((_, space)) = spaces.iter().find(|(s, _)| *s == det.side) {
                swap_finger(det, space, finger, self.to);
            }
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
}
