//! The 20 segment labels of the hand (paper §3: 5 palm regions + 3 segments per finger) and their
//! tables: label → joint → anatomical parameters, joint → keypoint, names and a colour palette.
//!
//! label = 4·finger + segment; finger 0 thumb, 1 index, 2 middle, 3 ring, 4 pinky (the order of
//! increasing hue); segment 0 the palm region in front of that finger (moved by the wrist), 1–3
//! proximal, middle, distal (for the thumb: metacarpal, proximal, distal phalanx).

use crate::anatomical::JOINT_PARAMS;
use crate::model::NUM_JOINTS;
use crate::skinning::JOINT_TO_KEYPOINT;

pub use sharpy_core::counts::{NUM_FINGERS, NUM_LABELS};
pub use sharpy_core::finger::{FINGER_NAMES, Finger};

/// MANO joints of each finger in label order, base to tip ([`Finger::mano_joints`]).
pub const FINGER_JOINTS: [[usize; 3]; NUM_FINGERS] = [
    Finger::Thumb.mano_joints(),
    Finger::Index.mano_joints(),
    Finger::Middle.mano_joints(),
    Finger::Ring.mano_joints(),
    Finger::Little.mano_joints(),
];

/// Index into `tip_vertices` (thumb, index, middle, ring, pinky) of each finger: the same order.
pub const FINGER_TIP: [usize; NUM_FINGERS] = [0, 1, 2, 3, 4];

/// Segment names.
pub const SEGMENT_NAMES: [&str; 4] = ["palm", "proximal", "middle", "distal"];

/// The label of finger `f`, segment `s`.
pub const fn label(finger: usize, segment: usize) -> u8 {
    (4 * finger + segment) as u8
}

/// Finger of a label.
pub const fn label_finger(label: u8) -> usize {
    label as usize / 4
}

/// Segment (0 palm, 1–3 along the finger) of a label.
pub const fn label_segment(label: u8) -> usize {
    label as usize % 4
}

/// "index_middle", "thumb_palm", … (`None` for labels ≥ 20).
pub fn label_name(label: u8) -> Option<String> {
    let l = label as usize;
    (l < NUM_LABELS).then(|| format!("{}_{}", FINGER_NAMES[l / 4], SEGMENT_NAMES[l % 4]))
}

/// The MANO joint whose rotation moves a label's segment: the wrist (0) for palm regions.
pub fn label_joint(label: u8) -> Option<usize> {
    let (f, s) = (label_finger(label), label_segment(label));
    match (f < NUM_FINGERS, s) {
        (false, _) => None,
        (true, 0) => Some(0),
        (true, s) => Some(FINGER_JOINTS[f][s - 1]),
    }
}

/// The anatomical parameters θ that move a label's segment (paper §5: segment → pose parameter).
/// Palm regions return an empty slice: they are moved by the global R and t only.
pub fn label_params(label: u8) -> &'static [usize] {
    label_joint(label).map_or(&[], |j| JOINT_PARAMS[j])
}

/// The label of a finger joint's segment; `None` for the wrist (it spans all 5 palm regions).
pub fn joint_label(joint: usize) -> Option<u8> {
    FINGER_JOINTS
        .iter()
        .enumerate()
        .find_map(|(f, js)| js.iter().position(|&j| j == joint).map(|s| label(f, s + 1)))
}

/// The keypoint (manopth order) of a joint.
pub fn joint_keypoint(joint: usize) -> Option<usize> {
    (joint < NUM_JOINTS).then(|| JOINT_TO_KEYPOINT[joint])
}

/// A display colour per label: one hue per finger, darker toward the palm.
pub fn label_color(label: u8) -> [u8; 3] {
    const BASE: [[f64; 3]; NUM_FINGERS] = [
        [230.0, 60.0, 60.0],
        [240.0, 170.0, 40.0],
        [70.0, 190.0, 80.0],
        [60.0, 130.0, 230.0],
        [170.0, 80.0, 220.0],
    ];
    let f = label_finger(label);
    if f >= NUM_FINGERS {
        return [128, 128, 128];
    }
    let shade = [0.45, 0.7, 0.85, 1.0][label_segment(label)];
    BASE[f].map(|c| (c * shade).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_round_trip() {
        for j in 1..NUM_JOINTS {
            let l = joint_label(j).expect("finger joint");
            assert_eq!(label_joint(l), Some(j));
            assert!(!label_params(l).is_empty());
        }
        assert_eq!(joint_label(0), None);
        let colors: std::collections::HashSet<_> = (0..NUM_LABELS as u8).map(label_color).collect();
        assert_eq!(colors.len(), 20);
        assert_eq!(label_name(9).as_deref(), Some("middle_proximal"));
    }
}
