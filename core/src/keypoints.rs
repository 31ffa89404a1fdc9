//! The 21 keypoints' skeleton (manopth order: wrist, then thumb, index, middle, ring and little
//! finger, four each from the base out): what sinks draw and what bone lengths are measured on.

use crate::counts::NUM_KEYPOINTS;

/// Number of bones: every keypoint but the wrist joins its parent.
pub const NUM_BONES: usize = NUM_KEYPOINTS - 1;

/// Parent of each keypoint; the wrist is its own.
pub const KEYPOINT_PARENTS: [usize; NUM_KEYPOINTS] = [
    0, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19,
];

/// Keypoint names, in keypoint order.
pub const KEYPOINT_NAMES: [&str; NUM_KEYPOINTS] = [
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    "index_mcp",
    "index_pip",
    "index_dip",
    "index_tip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "middle_tip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "ring_tip",
    "pinky_mcp",
    "pinky_pip",
    "pinky_dip",
    "pinky_tip",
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
            // A bone's child is named after its parent's finger.
            let finger = |n: &str| n.split('_').next().map(str::to_string);
            if parent != 0 {
                assert_eq!(finger(KEYPOINT_NAMES[k]), finger(KEYPOINT_NAMES[parent]));
            }
        }
    }
}
