//! The built-in procedural hand: a MANO-format model generated in code (no download), used as
//! the default model everywhere; deterministic, one topology for every shape.
//!
//! # Construction
//!
//! A control cage — a palm "box" of nine-column cross-section rings, four hexagonal ports on its
//! distal face and one on its radial side, each extruded into a finger tube of eight rings with
//! a capped tip — is built from a handful of proportions ([`params`]). One Catmull–Clark step
//! followed by the limit-point projection turns it into a smooth, closed, genus-0 quad mesh,
//! split into triangles. Since both steps are fixed linear maps, the surface is a linear function
//! of the cage and every shape has the same topology.
//!
//! Axes are MANO's for the right hand: fingers along −x, thumb side +z, dorsum +y (the palm faces
//! −y); the wrist joint is at the origin. The left hand is the mirror z → −z with re-wound faces.
//!
//! # Shape directions
//!
//! Each column of `shapedirs` is the central difference `(mesh(p + δ_k) − mesh(p − δ_k)) / 2` of
//! the surface at proportions moved one unit of β_k either way, so β ~ N(0, 1) as in MANO and
//! ±2 still gives a plausible hand.
//!
//! | β | meaning | one unit of β |
//! |---|---|---|
//! | 0 | overall size (about the wrist) | +5 % every length |
//! | 1 | palm width (and finger spacing) | +5 % |
//! | 2 | palm length (wrist → knuckles) | +5 % |
//! | 3 | finger length, index..pinky | +5 % |
//! | 4 | finger and thumb thickness | +6 % radii |
//! | 5 | thumb length | +6 % |
//! | 6 | index longer, ring shorter (2D:4D) | ±3 % |
//! | 7 | pinky length | +6 % |
//! | 8 | palm thickness | +7 % |
//! | 9 | finger spread | +0.035 rad fan between neighbours |
//!
//! # Other arrays
//!
//! - `J_regressor`: sparse rows over a thin slab of vertices around each joint, reweighted
//!   (non-negative, closest to uniform) so that `J_regressor · v_template` gives the intended
//!   joint centres exactly.
//! - `weights`: smooth; parent and child blend with a smoothstep over 1–2 cm across each joint.
//! - `posedirs`: an outward bulge of at most 1.2 mm · (1 − cos θ) around each finger joint and
//!   the thumb's MCP and IP, on the diagonal features R_ii − 1 of that joint; all other pose
//!   features (and the thumb's CMC) have zero correctives.
//! - `hands_components` is the 45×45 identity (a placeholder basis: the PCA pose prior lives in
//!   its own module) and `hands_mean` a mildly relaxed curl of the four fingers (flexion only).

pub(crate) mod cage;
pub mod mismatch;
pub(crate) mod params;
pub(crate) mod skin;
pub(crate) mod subdiv;

use crate::model::{HandModel, NUM_BETAS, NUM_HAND_POSE, NUM_POSE_FEATURES, PARENTS, Side};
use cage::{Cage, build_cage};
use params::{FINGER_JOINTS, Proportions};
use subdiv::{Stencil, apply, catmull_clark, compose, limit_stencil};

/// Fixed topology of the built-in surface: the cage → surface stencil and the triangles.
struct Topology {
    stencil: Stencil,
    triangles: Vec<[u32; 3]>,
    tips: [u32; 5],
}

fn topology(cage: &Cage) -> Topology {
    let sub = catmull_clark(cage.verts.len(), &cage.faces);
    let limit = limit_stencil(sub.stencil.len(), &sub.quads);
    let stencil = compose(&limit, &sub.stencil);
    // Split each quad (vertex, edge, face, edge point) along its edge-point diagonal.
    let triangles = sub
        .quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[3]], [q[1], q[2], q[3]]])
        .collect();
    // Tips in MANO keypoint order thumb, index, middle, ring, pinky (chains 4, 3, 2, 1, 0).
    let tips = [4, 3, 2, 1, 0].map(|c| sub.face_point[cage.cap_faces[c]]);
    Topology {
        stencil,
        triangles,
        tips,
    }
}

/// Vertices of the right-hand surface at the given proportions.
fn surface(topo: &Topology, p: &Proportions) -> Vec<[f64; 3]> {
    apply(&topo.stencil, &build_cage(p).verts)
}

/// A mildly relaxed rest pose for `hands_mean`: flexion (about +z) of every long-finger joint.
fn relaxed_mean() -> [f64; NUM_HAND_POSE] {
    let mut mean = [0.0; NUM_HAND_POSE];
    for chain in FINGER_JOINTS {
        for (j, angle) in chain.iter().zip([0.15, 0.25, 0.12]) {
            mean[(j - 1) * 3 + 2] = angle;
        }
    }
    mean
}

/// The built-in procedural hand for `side`, in MANO format (about 1.5 k vertices).
///
/// Deterministic and fast (a few milliseconds): the same call always returns the same model.
pub fn builtin_hand(side: Side) -> HandModel {
    let rest = Proportions::default();
    let cage = build_cage(&rest);
    let topo = topology(&cage);
    let v_template = apply(&topo.stencil, &cage.verts);
    let membership = apply(&topo.stencil, &cage.membership);
    let nv = v_template.len();

    let mut shapedirs = vec![0.0; nv * 3 * NUM_BETAS];
    for k in 0..NUM_BETAS {
        let plus = surface(&topo, &Proportions::with_beta(k, 1.0));
        let minus = surface(&topo, &Proportions::with_beta(k, -1.0));
        for v in 0..nv {
            for a in 0..3 {
                shapedirs[(v * 3 + a) * NUM_BETAS + k] = 0.5 * (plus[v][a] - minus[v][a]);
            }
        }
    }

    let normals = skin::blend_normals(&cage.joints, &cage.bone_dirs);
    let weights = skin::skin_weights(&v_template, &membership, &cage.joints, &normals);
    let j_regressor = skin::joint_regressor(&v_template, &membership, &cage.joints, &normals);
    let posedirs = skin::pose_correctives(&v_template, &weights, &cage.joints, &normals);

    let mut hands_components = vec![0.0; NUM_HAND_POSE * NUM_HAND_POSE];
    for i in 0..NUM_HAND_POSE {
        hands_components[i * NUM_HAND_POSE + i] = 1.0;
    }
    let right = HandModel {
        side: Side::Right,
        v_template,
        faces: topo.triangles,
        shapedirs,
        posedirs,
        j_regressor,
        weights,
        parents: PARENTS,
        hands_components,
        hands_mean: relaxed_mean(),
        tip_vertices: topo.tips,
    };
    match side {
        Side::Right => right,
        Side::Left => mirror(right),
    }
}

/// The mirror image z → −z of a model: vertices and blend shapes mirrored, faces re-wound so
/// that normals still point outward, pose features conjugated (R ↦ M R M, M = diag(1, 1, −1)).
pub fn mirror(mut m: HandModel) -> HandModel {
    let sign = |a: usize| if a == 2 { -1.0 } else { 1.0 };
    for v in &mut m.v_template {
        v[2] = -v[2];
    }
    for f in &mut m.faces {
        f.swap(1, 2);
    }
    let nv = m.v_template.len();
    for v in 0..nv {
        for k in 0..NUM_BETAS {
            m.shapedirs[(v * 3 + 2) * NUM_BETAS + k] *= -1.0;
        }
        for a in 0..3 {
            for p in 0..NUM_POSE_FEATURES {
                // Feature (joint, r, c) of the mirrored pose is M_rr·M_cc times the original.
                let (r, c) = ((p % 9) / 3, p % 3);
                m.posedirs[(v * 3 + a) * NUM_POSE_FEATURES + p] *= sign(a) * sign(r) * sign(c);
            }
        }
    }
    // Axis-angle ω of a mirrored rotation is −M·ω.
    for j in 0..15 {
        for a in 0..3 {
            m.hands_mean[j * 3 + a] *= -sign(a);
        }
    }
    for row in 0..NUM_HAND_POSE {
        for j in 0..NUM_HAND_POSE / 3 {
            for a in 0..3 {
                m.hands_components[row * NUM_HAND_POSE + j * 3 + a] *= -sign(a);
            }
        }
    }
    m.side = match m.side {
        Side::Left => Side::Right,
        Side::Right => Side::Left,
    };
    m
}

/// The joint centres the built-in hand was designed with (MANO order, rest shape), which
/// `J_regressor · v_template` reproduces to well under a millimetre.
pub fn intended_joints(side: Side) -> [[f64; 3]; 16] {
    let joints = build_cage(&Proportions::default()).joints;
    match side {
        Side::Right => joints,
        Side::Left => joints.map(|j| [j[0], j[1], -j[2]]),
    }
}
