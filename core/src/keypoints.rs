//! The 21 keypoints' skeleton (manopth order: wrist, then thumb, index, middle, ring and little
//! finger, four each from the base out): what sinks draw and what bone lengths are measured on.

use crate::counts::NUM_KEYPOINTS;

/// Number of bones: every keypoint but the wrist joins its parent.
pub const NUM_BONES: usize = NUM_KEYPOINTS - 1;

/// Parent of each keypoint; the wrist is its own.
pub const KEYPOINT_PARENTS: [usize; NUM_KEYPOINTS] = [
    0, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19,
];

/// The bones as (parent, child) keypoint indices, child order.
pub fn bones() -> impl Iterator<Item = (usize, usize)> {
    (1..NUM_KEYPOINTS).map(|k| (KEYPOINT_PARENTS[k], k))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_finger_chains_from_the_wrist() {
        assert_eq!(bones().count(), NUM_BONES);
        for (parent, k) in bones() {
            // Each finger's base hangs off the wrist, the rest off the keypoint before.
            let expect = if (k - 1) % 4 == 0 { 0 } else { k - 1 };
            assert_eq!(parent, expect, "keypoint {k}");
        }
    }
}
