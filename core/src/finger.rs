//! The five fingers, in the one order the keypoints and the segment labels share (thumb first),
//! with each finger's keypoints and MANO joints: what every layer that loops over fingers uses.
//! Other orders (θ's long fingers, the built-in cage's palm from ulnar to radial) are named
//! arrays of [`Finger`]s, not numbers of their own.

use crate::counts::NUM_FINGERS;

/// A finger of the hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Finger {
    /// The thumb.
    Thumb,
    /// The index finger.
    Index,
    /// The middle finger.
    Middle,
    /// The ring finger.
    Ring,
    /// The little finger (pinky).
    Little,
}

/// Finger names in [`Finger::ALL`] order, as results and reports spell them.
pub const FINGER_NAMES: [&str; NUM_FINGERS] = ["thumb", "index", "middle", "ring", "pinky"];

impl Finger {
    /// Every finger, thumb first: the order of keypoints, segment labels and per-finger arrays.
    pub const ALL: [Finger; NUM_FINGERS] = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Ring,
        Finger::Little,
    ];

    /// The four long fingers, index first: the order of their parameters in θ.
    pub const LONG: [Finger; 4] = [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little];

    /// Position in [`Finger::ALL`] (the thumb is 0).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The finger at position `i` of [`Finger::ALL`].
    pub fn from_index(i: usize) -> Option<Finger> {
        Finger::ALL.get(i).copied()
    }

    /// "thumb", "index", "middle", "ring" or "pinky".
    pub const fn name(self) -> &'static str {
        FINGER_NAMES[self.index()]
    }

    /// Its keypoints base to tip: MCP, PIP, DIP, tip (thumb: CMC, MCP, IP, tip).
    pub const fn keypoints(self) -> [usize; 4] {
        let base = 1 + 4 * self.index();
        [base, base + 1, base + 2, base + 3]
    }

    /// Its MANO joints base to tip (thumb: CMC, MCP, IP; long fingers: MCP, PIP, DIP).
    pub const fn mano_joints(self) -> [usize; 3] {
        match self {
            Finger::Thumb => [13, 14, 15],
            Finger::Index => [1, 2, 3],
            Finger::Middle => [4, 5, 6],
            Finger::Ring => [10, 11, 12],
            Finger::Little => [7, 8, 9],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keypoints::KEYPOINT_PARENTS;

    #[test]
    fn each_fingers_keypoints_chain_from_the_wrist() {
        for f in Finger::ALL {
            assert_eq!(Finger::from_index(f.index()), Some(f));
            let k = f.keypoints();
            assert_eq!(KEYPOINT_PARENTS[k[0]], 0, "{}", f.name());
            for w in k.windows(2) {
                assert_eq!(KEYPOINT_PARENTS[w[1]], w[0], "{}", f.name());
            }
        }
        let mut joints: Vec<usize> = Finger::ALL.iter().flat_map(|f| f.mano_joints()).collect();
        joints.sort_unstable();
        assert_eq!(joints, (1..16).collect::<Vec<_>>(), "each MANO finger joint once");
    }
}
