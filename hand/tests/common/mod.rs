//! Shared test fixtures: a small synthetic MANO-like hand (random vertices around MANO's skeleton,
//! smooth random weights, random blend shapes) and a deterministic random number generator.
#![allow(dead_code)]

use sharpy_hand::model::{HandModel, NUM_BETAS, NUM_JOINTS, NUM_POSE_FEATURES, PARENTS, Side};

/// The tests' seeded generator.
pub use sharpy_rng::SplitMix64 as Rng;

/// MANO-like rest joints of a right hand (fingers −x, thumb +z, thickness y), metres.
pub const SKELETON: [[f64; 3]; NUM_JOINTS] = [
    [0.0, 0.0, 0.0],
    [-0.090, 0.0, 0.026],
    [-0.133, 0.0, 0.028],
    [-0.158, 0.0, 0.029],
    [-0.095, 0.0, 0.004],
    [-0.143, 0.0, 0.004],
    [-0.171, 0.0, 0.004],
    [-0.080, 0.0, -0.040],
    [-0.113, 0.0, -0.043],
    [-0.133, 0.0, -0.045],
    [-0.090, 0.0, -0.018],
    [-0.136, 0.0, -0.020],
    [-0.162, 0.0, -0.021],
    [-0.025, -0.010, 0.025],
    [-0.050, -0.014, 0.052],
    [-0.072, -0.015, 0.068],
];

/// Fingertips (thumb, index, middle, ring, pinky).
pub const TIPS: [[f64; 3]; 5] = [
    [-0.092, -0.015, 0.080],
    [-0.180, 0.0, 0.030],
    [-0.194, 0.0, 0.004],
    [-0.184, 0.0, -0.022],
    [-0.152, 0.0, -0.047],
];

/// The child point of each joint's bone (a joint or a tip).
fn child(j: usize) -> [f64; 3] {
    match j {
        0 => [-0.09, 0.0, 0.0],
        3 => TIPS[1],
        6 => TIPS[2],
        9 => TIPS[4],
        12 => TIPS[3],
        15 => TIPS[0],
        _ => SKELETON[j + 1],
    }
}

/// A synthetic right or left (z-mirrored) hand with about `per_bone × 16` vertices. With
/// `posedirs = false` the pose blend shapes are zero (Jacobians are then exact).
pub fn synthetic_hand(side: Side, per_bone: usize, posedirs: bool, seed: u64) -> HandModel {
    let mut rng = Rng(seed);
    let mut v_template = Vec::new();
    let mut weights = Vec::new();
    let mut j_regressor = vec![Vec::new(); NUM_JOINTS];
    // Four regressor vertices around each joint, so J = skeleton at β = 0.
    for (j, p) in SKELETON.iter().enumerate() {
        for (dy, dz) in [(0.006, 0.0), (-0.006, 0.0), (0.0, 0.006), (0.0, -0.006)] {
            j_regressor[j].push((v_template.len() as u32, 0.25));
            v_template.push([p[0], p[1] + dy, p[2] + dz]);
            let mut w = [0.0; NUM_JOINTS];
            w[j] = 0.7;
            w[PARENTS[j].max(0) as usize] += 0.3;
            weights.push(w);
        }
    }
    let mut tip_vertices = [0u32; 5];
    for (f, t) in TIPS.iter().enumerate() {
        tip_vertices[f] = v_template.len() as u32;
        v_template.push(*t);
        let j = [15, 3, 6, 12, 9][f];
        let mut w = [0.0; NUM_JOINTS];
        w[j] = 0.9;
        w[PARENTS[j] as usize] = 0.1;
        weights.push(w);
    }
    for j in 0..NUM_JOINTS {
        let (a, b) = (SKELETON[j], child(j));
        for _ in 0..per_bone {
            let s = rng.range(0.0, 1.0);
            let p = [
                a[0] + s * (b[0] - a[0]) + rng.range(-0.003, 0.003),
                a[1] + s * (b[1] - a[1]) + rng.range(-0.009, 0.009),
                a[2] + s * (b[2] - a[2]) + rng.range(-0.008, 0.008),
            ];
            v_template.push(p);
            // Smooth blend: parent near the base, the joint itself, its child joint near the end.
            let mut w = [0.0; NUM_JOINTS];
            let wp = (0.5 - s).max(0.0) * rng.range(0.5, 1.0);
            let wc = (s - 0.6).max(0.0) * rng.range(0.5, 1.0);
            w[j] = 1.0;
            if j > 0 {
                w[PARENTS[j] as usize] += wp;
            }
            if let Some(c) = (j + 1..NUM_JOINTS).find(|&c| PARENTS[c] == j as i32) {
                w[c] += wc;
            }
            let sum: f64 = w.iter().sum();
            w.iter_mut().for_each(|x| *x /= sum);
            weights.push(w);
        }
    }
    let n = v_template.len();
    let shapedirs: Vec<f64> = (0..n * 3 * NUM_BETAS).map(|_| rng.range(-0.004, 0.004)).collect();
    let posedirs: Vec<f64> = (0..n * 3 * NUM_POSE_FEATURES)
        .map(|_| if posedirs { rng.range(-0.002, 0.002) } else { 0.0 })
        .collect();
    let faces: Vec<[u32; 3]> = (0..n as u32 - 2).map(|i| [i, i + 1, i + 2]).collect();
    let hands_components: Vec<f64> = (0..45 * 45).map(|_| rng.range(-0.3, 0.3)).collect();
    let mut hands_mean = [0.0; 45];
    hands_mean.iter_mut().for_each(|m| *m = rng.range(-0.3, 0.3));
    let mut model = HandModel {
        side: Side::Right,
        v_template,
        faces,
        shapedirs,
        posedirs,
        j_regressor,
        weights,
        parents: PARENTS,
        hands_components,
        hands_mean,
        tip_vertices,
    };
    if side == Side::Left {
        mirror_z(&mut model);
    }
    model
}

/// Mirrors a right model z → −z into a left one (faces flipped to stay counter-clockwise).
pub fn mirror_z(model: &mut HandModel) {
    model.side = Side::Left;
    model.v_template.iter_mut().for_each(|v| v[2] = -v[2]);
    let n = model.v_template.len();
    for v in 0..n {
        for k in 0..NUM_BETAS {
            model.shapedirs[(v * 3 + 2) * NUM_BETAS + k] *= -1.0;
        }
        for p in 0..NUM_POSE_FEATURES {
            model.posedirs[(v * 3 + 2) * NUM_POSE_FEATURES + p] *= -1.0;
        }
    }
    model.faces.iter_mut().for_each(|f| f.swap(1, 2));
}

/// Random axis-angle components in [−a, a].
pub fn random_vec<const N: usize>(rng: &mut Rng, a: f64) -> [f64; N] {
    let mut x = [0.0; N];
    x.iter_mut().for_each(|v| *v = rng.range(-a, a));
    x
}
