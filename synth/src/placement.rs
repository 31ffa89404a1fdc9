//! Where the synthetic world puts things: the hands' base orientation and random turns, the
//! egocentric placement over a table, a box held between two hands, and the forearm below a wrist.

use crate::SynthConfig;
use crate::generator::{SynthError, TABLE, scene_seed};
use crate::render::{PosedHand, Prop};
use crate::rng::Rng;
use crate::scene::{Background, Material, SceneStyle, cuboid, render_background};
use sharpy_core::vec3::{mat_mul, mat_vec, norm, sub, transpose};
use sharpy_geometry::{Intrinsics, TriMesh};
use sharpy_hand::Side;
use sharpy_hand::rotation::{log_rotation, rodrigues};
use sharpy_messages::HandTruth;

/// The palm-to-camera, fingers-up orientation: hand x (fingers −x) → camera y, hand y (dorsum)
/// → camera z, hand z → camera x; a rotation of 120° about (1, 1, 1).
pub(crate) fn base_rotation() -> [[f64; 3]; 3] {
    let a = 2.0 * std::f64::consts::PI / 3.0 / 3f64.sqrt();
    rodrigues([a, a, a])
}

/// A turn (axis-angle) of up to `max_angle` rad about a uniformly random axis.
pub(crate) fn random_turn(rng: &mut Rng, max_angle: f64) -> [f64; 3] {
    let angle = rng.range(0.0, max_angle);
    let axis = [rng.normal(), rng.normal(), rng.normal()];
    let norm = (axis.iter().map(|a| a * a).sum::<f64>()).sqrt().max(1e-9);
    axis.map(|a| a / norm * angle)
}

/// A random egocentric hand: (turn applied on top of [`base_rotation`], wrist position).
///
/// From the upright palm-to-camera base, a half turn about the camera's y axis shows the back of
/// the hand; a tilt of 30–75° about x points the fingers away from the camera (and up the image)
/// and the forearm towards it and down; then a yaw of up to ±35° (hands angled inwards), a roll of
/// the forearm (pronation) up to ±60° and a random jitter of up to 0.3 rad.
pub(crate) fn egocentric_placement(rng: &mut Rng, side: Side, hands: usize) -> ([f64; 3], [f64; 3]) {
    use std::f64::consts::PI;
    let inward = if side == Side::Left { 1.0 } else { -1.0 };
    let show_back = rodrigues([0.0, PI, 0.0]);
    let tilt = rodrigues([-rng.range(0.52, 1.31), 0.0, 0.0]);
    let yaw = rodrigues([0.0, inward * rng.range(-0.2, 0.61), 0.0]);
    let base = base_rotation();
    // The forearm is the hand's +x axis; roll about it in the hand frame, before the base.
    let roll = rodrigues([rng.range(-1.05, 1.05), 0.0, 0.0]);
    let jitter = rodrigues(random_turn(rng, 0.3));
    let hand_to_camera = mat_mul(
        &jitter,
        &mat_mul(
            &yaw,
            &mat_mul(&tilt, &mat_mul(&show_back, &mat_mul(&base, &roll))),
        ),
    );
    let turn = log_rotation(&mat_mul(&hand_to_camera, &transpose(&base)));
    let z = rng.range(0.3, 0.65);
    let x = if hands == 2 {
        -inward * rng.range(0.04, 0.2) * z / 0.45
    } else {
        rng.range(-0.15, 0.15) * z / 0.45
    };
    // The lower half of the image (the VGA camera's bottom edge is at y/z ≈ 0.46).
    let y = rng.range(0.1, 0.4) * z;
    (turn, [x, y, z])
}

/// The egocentric scene of frame `index`: the camera pitched down by 35–65° over a table 1–12 cm
/// below the lowest point of the hands (so they hover over it, as over a desk).
pub(crate) fn table_scene(
    cfg: &SynthConfig,
    intr: &Intrinsics,
    index: u64,
    posed: &[PosedHand],
) -> Result<(SceneStyle, Background), SynthError> {
    let mut rng = Rng::stream(cfg.seed, TABLE, index);
    let pitch = rng.range(0.61, 1.13);
    let (s, c) = pitch.sin_cos();
    // Height below the camera in the level (unpitched) frame: y·cos + z·sin of a camera point.
    let lowest = posed
        .iter()
        .flat_map(|h| &h.vertices)
        .map(|v| v[1] as f64 * c + v[2] as f64 * s)
        .fold(0.0, f64::max);
    let table_y = lowest + rng.range(0.01, 0.12);
    let looking_down = Some((pitch as f32, table_y as f32));
    let style = SceneStyle::with_photos(scene_seed(cfg.seed, index), looking_down, &cfg.photos.0);
    let background = render_background(&style, intr)?;
    Ok((style, background))
}

/// In 40 % of the frames with two hands 6–30 cm apart, a box held between them: centred between
/// the palm centres (the mean of the wrist and the four knuckles), as long as the gap less 2 cm
/// along the line between them, 5–12 cm in its other sizes, striped or checkered; it hides parts
/// of both hands, as a held object does.
pub(crate) fn held_box(rng: &mut Rng, truths: &[HandTruth]) -> Option<Prop> {
    let [a, b] = truths else { return None };
    let palm = |t: &HandTruth| {
        let k = [0usize, 5, 9, 13, 17].map(|i| t.keypoints[i]);
        [0, 1, 2].map(|c| k.iter().map(|p| p[c]).sum::<f64>() / 5.0)
    };
    let (pa, pb) = (palm(a), palm(b));
    let d = sub(pb, pa);
    let gap = norm(d);
    if !(0.06..=0.3).contains(&gap) || rng.uniform() >= 0.4 {
        return None;
    }
    let centre = [0, 1, 2].map(|c| ((pa[c] + pb[c]) / 2.0) as f32);
    let half = [
        ((gap - 0.02).max(0.03) / 2.0) as f32,
        (rng.range(0.05, 0.12) / 2.0) as f32,
        (rng.range(0.05, 0.12) / 2.0) as f32,
    ];
    // The box's x axis along the hands' line, seen from above (a yaw about the camera's y).
    let yaw = (-d[2]).atan2(d[0]) as f32;
    let c1 = [0, 1, 2].map(|_| rng.range(0.1, 0.9) as f32);
    let c2 = c1.map(|c| (1.0 - c) * 0.8 + 0.1);
    let material = if rng.below(2) == 0 {
        Material::Striped {
            a: c1,
            b: c2,
            period: 0.03,
        }
    } else {
        Material::Checker {
            a: c1,
            b: c2,
            size: 0.02,
        }
    };
    Some(Prop {
        mesh: cuboid(centre, half, yaw),
        material,
    })
}

/// A forearm: a flattened capsule from just behind the wrist along the hand's proximal axis (+x
/// in the hand frame), so the hand does not float; it is not part of the hand's mask.
pub(crate) fn forearm_mesh(rot: &[[f64; 3]; 3], wrist: [f64; 3], size_beta: f64) -> TriMesh {
    let s = 1.0 + 0.05 * size_beta;
    let r = (0.024 * s) as f32;
    let mut m = TriMesh::capsule(
        [(0.03 * s) as f32, 0.0, 0.0],
        [(0.3 * s) as f32, 0.0, 0.0],
        r,
        4,
        16,
    );
    for v in &mut m.vertices {
        // Flatter dorsal–palmar (y), wider radial–ulnar (z), like a wrist.
        let local = [v[0] as f64, v[1] as f64 * 0.7, v[2] as f64 * 1.25];
        let p = mat_vec(rot, local);
        *v = [0, 1, 2].map(|a| (p[a] + wrist[a]) as f32);
    }
    m
}
