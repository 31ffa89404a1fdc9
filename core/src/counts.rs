//! The sizes every layer agrees on: of the hand model, its pose and shape, its keypoints and its
//! segment labels. Messages use them for fixed-size data, the model and the tracker for loops.

/// Number of joints of a MANO hand (wrist + 15 finger joints).
pub const NUM_JOINTS: usize = 16;
/// Number of shape coefficients β.
pub const NUM_BETAS: usize = 10;
/// Number of keypoints: 16 joints + 5 fingertips.
pub const NUM_KEYPOINTS: usize = 21;
/// Length of MANO's full axis-angle pose: the global rotation (3) and 15 joints (3 each).
pub const NUM_FULL_POSE: usize = 48;
/// Length of MANO's hand pose without the global rotation: 15 joints, 3 each.
pub const NUM_HAND_POSE: usize = NUM_FULL_POSE - 3;
/// Number of anatomical pose parameters θ (paper §2, "Hand Model").
pub const NUM_ANATOMICAL: usize = 23;
/// Number of segment labels: per finger its palm region and three segments.
pub const NUM_LABELS: usize = 20;
/// Number of fingers (thumb first).
pub const NUM_FINGERS: usize = 5;
