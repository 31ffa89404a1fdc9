//! The MANO-format hand model as plain arrays: what the loader fills, the built-in hand generates
//! and every later computation (skinning, Jacobians, correspondence space) reads.

pub use sharpy_core::counts::{NUM_BETAS, NUM_HAND_POSE, NUM_JOINTS, NUM_KEYPOINTS};
/// Length of the pose-corrective feature: vec(R_k − I) for joints 1..15.
pub const NUM_POSE_FEATURES: usize = (NUM_JOINTS - 1) * 9;
/// MANO's kinematic tree: parent of each joint (−1 for the wrist).
pub const PARENTS: [i32; NUM_JOINTS] = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14];
/// Fingertip vertices of the original MANO right/left mesh (778 vertices), in the order thumb,
/// index, middle, ring, pinky. Used when a MANO file carries no `tip_vertices` array.
pub const MANO_TIP_VERTICES: [u32; sharpy_core::counts::NUM_FINGERS] = [745, 317, 444, 556, 673];

pub use sharpy_core::Side;

/// A hand model in MANO format. All lengths in metres. Arrays are row-major and flattened exactly
/// as in the MANO `.npz`/`.pkl` files so that conversions are copies.
#[derive(Clone, Debug, PartialEq)]
pub struct HandModel {
    /// Left or right hand.
    pub side: Side,
    /// Rest-pose vertices (V).
    pub v_template: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from outside (F).
    pub faces: Vec<[u32; 3]>,
    /// Shape blend shapes, V×3×10 flattened: index `(v * 3 + axis) * 10 + k`.
    pub shapedirs: Vec<f64>,
    /// Pose blend shapes, V×3×135 flattened: index `(v * 3 + axis) * 135 + p`.
    pub posedirs: Vec<f64>,
    /// Joint regressor, 16 sparse rows of (vertex, weight).
    pub j_regressor: Vec<Vec<(u32, f64)>>,
    /// Skinning weights per vertex (V×16), each row sums to 1.
    pub weights: Vec<[f64; NUM_JOINTS]>,
    /// Parent of each joint, from `kintree_table[0]` (−1 for the root).
    pub parents: [i32; NUM_JOINTS],
    /// PCA pose basis, 45×45 ([`NUM_HAND_POSE`]²) flattened row-major (row = component).
    pub hands_components: Vec<f64>,
    /// Mean pose (45), added to PCA poses unless `flat_hand_mean`.
    pub hands_mean: [f64; NUM_HAND_POSE],
    /// Fingertip vertices: thumb, index, middle, ring, pinky.
    pub tip_vertices: [u32; 5],
}

impl HandModel {
    /// Number of vertices V.
    pub fn num_vertices(&self) -> usize {
        self.v_template.len()
    }
}
