//! The scripted motions of the synthetic source: cosine-eased keyframes in the 23-DoF anatomical
//! space (always inside the limits of DESIGN.md) plus a smooth global turn and drift of the hand.
//!
//! Every script plays over the whole frame count (a 300-frame `abduction` moves half as fast as a
//! 150-frame one) and starts and ends in the same open, palm-to-camera pose, so `tour` can chain
//! them without jumps.

use crate::rng::Rng;
use sharpy_core::vec3::normalize_divided;
use sharpy_hand::anatomical::{
    DIP_BEND, MCP_BEND, MCP_SPLAY, PIP_BEND, THUMB_THETA, clamped, long_finger_theta, theta_from,
};
use sharpy_hand::{ANATOMICAL_LIMITS, NUM_ANATOMICAL};

/// Names of the sequences, as the `sequence` parameter takes them (the default first).
pub const SEQUENCE_NAMES: &[&str] = Sequence::NAMES;

/// A scripted motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sequence {
    /// All of the below in turn (abduction, hyperextension, fist, ball rotation, random), each a
    /// fifth of the frames: the default benchmark.
    Tour,
    /// Finger abduction/adduction (spread and close), three times, palm to the camera.
    Abduction,
    /// MCP (and DIP) hyperextension of the four fingers and the thumb, three times.
    Hyperextension,
    /// Open hand → fist → open, twice.
    Fist,
    /// A ball-holding grasp (a real sphere is rendered in the hand) while the wrist rotates
    /// ±100° about the forearm, so the fingers are hidden in turn.
    BallRotation,
    /// Random plausible poses (correlated finger curl, moderate splay and thumb) with random turns
    /// and drift, a new pose about every 25 frames.
    Random,
    /// Fingers hidden behind the others: the open hand, fingers together, turns edge-on (90°
    /// about the forearm), first with the index towards the camera, then the little finger, and
    /// the fingers behind spread and close again while they are hidden — the truth moves where
    /// the camera cannot see it, for the uncertainty evaluation (not part of `tour`).
    HiddenFinger,
    /// For both hands (`side: both`): the right hand moves over to the left one and passes in
    /// front of it (hand–hand occlusion: most of the left hand hidden at the crossing), spreading
    /// its fingers there, and back; the left hand drifts a little towards it (not part of `tour`).
    Crossing,
}

sharpy_core::choice_names!(Sequence {
    Tour => "tour",
    Abduction => "abduction",
    Hyperextension => "hyperextension",
    Fist => "fist",
    BallRotation => "ball_rotation",
    Random => "random",
    HiddenFinger => "hidden_finger",
    Crossing => "crossing",
});

/// The hand's state at one instant, before it is placed in front of the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Anatomical pose θ (rad), within [`ANATOMICAL_LIMITS`].
    pub theta: [f64; NUM_ANATOMICAL],
    /// Turn of the hand about its wrist, axis-angle in the camera frame (rad), applied after the
    /// palm-to-camera base orientation.
    pub turn: [f64; 3],
    /// Offset of the wrist from its home position (m, camera frame).
    pub offset: [f64; 3],
    /// How much the ball is there, 0–1 (its radius scales with it; 0 = no ball).
    pub ball: f64,
}

impl Motion {
    /// Component-wise blend `a + (b − a)·w`.
    fn lerp(a: &Motion, b: &Motion, w: f64) -> Motion {
        let mix = |x: f64, y: f64| x + (y - x) * w;
        Motion {
            theta: std::array::from_fn(|i| mix(a.theta[i], b.theta[i])),
            turn: std::array::from_fn(|i| mix(a.turn[i], b.turn[i])),
            offset: std::array::from_fn(|i| mix(a.offset[i], b.offset[i])),
            ball: mix(a.ball, b.ball),
        }
    }
}

/// Per-finger values [MCP bend, MCP splay, PIP, DIP] for index, middle, ring, pinky, and the 7
/// thumb values, into θ (`sharpy_hand::anatomical` holds the layout).
fn pose(fingers: [[f64; 4]; 4], thumb: [f64; 7]) -> [f64; NUM_ANATOMICAL] {
    theta_from(fingers, thumb)
}

/// The open, relaxed hand every script starts and ends with.
pub fn neutral_theta() -> [f64; NUM_ANATOMICAL] {
    pose(
        [
            [0.05, -0.05, 0.15, 0.05],
            [0.05, 0.0, 0.15, 0.05],
            [0.05, 0.04, 0.15, 0.05],
            [0.08, 0.08, 0.18, 0.05],
        ],
        [0.1, 0.0, 0.0, 0.1, 0.0, 0.0, 0.1],
    )
}

fn still(theta: [f64; NUM_ANATOMICAL]) -> Motion {
    Motion {
        theta,
        turn: [0.0; 3],
        offset: [0.0; 3],
        ball: 0.0,
    }
}

/// Fingers spread wide (positive splay turns a finger toward the pinky side).
fn spread() -> [f64; NUM_ANATOMICAL] {
    pose(
        [
            [0.05, -0.35, 0.15, 0.05],
            [0.05, 0.0, 0.15, 0.05],
            [0.05, 0.22, 0.15, 0.05],
            [0.08, 0.42, 0.18, 0.05],
        ],
        [0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.05],
    )
}

/// Fingers pressed together.
fn adducted() -> [f64; NUM_ANATOMICAL] {
    pose(
        [
            [0.05, 0.1, 0.15, 0.05],
            [0.05, 0.0, 0.15, 0.05],
            [0.05, -0.06, 0.15, 0.05],
            [0.08, -0.12, 0.18, 0.05],
        ],
        [0.2, 0.25, 0.0, 0.1, 0.0, 0.0, 0.1],
    )
}

fn hyperextended() -> [f64; NUM_ANATOMICAL] {
    pose(
        [
            [-0.7, -0.05, 0.1, -0.25],
            [-0.75, 0.0, 0.1, -0.25],
            [-0.7, 0.04, 0.1, -0.25],
            [-0.65, 0.08, 0.1, -0.25],
        ],
        [0.0, 0.0, 0.0, -0.5, 0.0, 0.0, -0.4],
    )
}

fn fist() -> [f64; NUM_ANATOMICAL] {
    pose(
        [
            [1.4, 0.05, 1.75, 0.9],
            [1.45, 0.0, 1.8, 0.9],
            [1.45, -0.03, 1.8, 0.9],
            [1.4, -0.06, 1.7, 0.85],
        ],
        [0.55, 0.35, 0.3, 0.7, 0.0, 0.0, 0.8],
    )
}

/// A random closing or closed fist for training data: 60–100 % of the way from the open hand to
/// the fist (thumb across the curled fingers), every joint jittered by up to ±0.12 rad.
pub fn random_fist(rng: &mut Rng) -> [f64; NUM_ANATOMICAL] {
    let t = rng.range(0.6, 1.0);
    toward(&fist(), |_| t, 0.12, rng)
}

/// θ from the open hand a share `t(i)` of the way to `target` per parameter, each jittered by up
/// to ±`jitter` rad, within the anatomical limits.
fn toward(
    target: &[f64; NUM_ANATOMICAL],
    t: impl Fn(usize) -> f64,
    jitter: f64,
    rng: &mut Rng,
) -> [f64; NUM_ANATOMICAL] {
    let open = neutral_theta();
    clamped(std::array::from_fn(|i| {
        open[i] + t(i) * (target[i] - open[i]) + rng.range(-jitter, jitter)
    }))
}

/// A random hand with fingers bent back for training data: each finger (and the thumb) 20–100 %
/// of the way from the open hand to the `hyperextension` sequence's pose (MCP to −0.75 rad, DIP to
/// −0.25), every joint jittered by up to ±0.08 rad. The random poses never bend a finger back
/// beyond MCP −0.3 and DIP −0.08.
pub fn random_hyperextension(rng: &mut Rng) -> [f64; NUM_ANATOMICAL] {
    // One share per finger (θ's groups of four) and one for the thumb.
    let share: [f64; 5] = std::array::from_fn(|_| rng.range(0.2, 1.0));
    toward(&hyperextended(), |i| share[(i / 4).min(4)], 0.08, rng)
}

/// The ball grasp: fingers curled around a sphere, thumb opposed.
pub fn grasp() -> [f64; NUM_ANATOMICAL] {
    pose(
        [
            [0.6, -0.15, 0.85, 0.4],
            [0.6, 0.0, 0.9, 0.4],
            [0.6, 0.1, 0.9, 0.4],
            [0.65, 0.2, 0.85, 0.4],
        ],
        [0.5, 0.45, 0.3, 0.3, 0.0, 0.0, 0.35],
    )
}

/// Keyframes (phase in [0, 1], motion), increasing phases, at least one.
type Keys = Vec<(f64, Motion)>;

/// Evenly spaced keys over [0, 1].
fn even(motions: Vec<Motion>) -> Keys {
    let n = motions.len().max(2) - 1;
    motions
        .into_iter()
        .enumerate()
        .map(|(i, m)| (i as f64 / n as f64, m))
        .collect()
}

/// Cosine-eased interpolation: zero velocity at every key, smooth in between.
fn ease(keys: &Keys, s: f64) -> Motion {
    let Some(first) = keys.first() else {
        return still(neutral_theta());
    };
    if s <= first.0 {
        return first.1;
    }
    for w in keys.windows(2) {
        let ((s0, a), (s1, b)) = (&w[0], &w[1]);
        if s <= *s1 {
            let u = if s1 > s0 { (s - s0) / (s1 - s0) } else { 1.0 };
            let e = 0.5 - 0.5 * (std::f64::consts::PI * u).cos();
            return Motion::lerp(a, b, e);
        }
    }
    keys.last().map_or(first.1, |k| k.1)
}

fn abduction_keys() -> Keys {
    let (n, s, a) = (still(neutral_theta()), still(spread()), still(adducted()));
    even(vec![n, s, a, s, a, s, a, n])
}

fn hyperextension_keys() -> Keys {
    let (n, h) = (still(neutral_theta()), still(hyperextended()));
    even(vec![n, h, n, h, n, h, n])
}

fn fist_keys() -> Keys {
    let (n, f) = (still(neutral_theta()), still(fist()));
    even(vec![n, f, n, f, n])
}

fn ball_keys() -> Keys {
    let n = still(neutral_theta());
    let mut g = still(grasp());
    g.ball = 1.0;
    // Turns about the camera's vertical axis = the forearm: pronation / supination.
    let turn = |deg: f64| {
        let mut m = g;
        m.turn = [0.0, deg.to_radians(), 0.0];
        m
    };
    vec![
        (0.0, n),
        (0.12, g),
        (0.3, turn(100.0)),
        (0.55, turn(-100.0)),
        (0.75, turn(60.0)),
        (0.88, g),
        (1.0, n),
    ]
}

/// The open hand, fingers pressed together ([`adducted`]'s splay), except the fingers `spread`
/// (0 index … 3 pinky), which take [`spread`]'s splay; thumb as in [`neutral_theta`].
fn splayed(spread_fingers: &[usize]) -> [f64; NUM_ANATOMICAL] {
    let (mut t, (closed, open)) = (neutral_theta(), (adducted(), spread()));
    for k in 0..4 {
        let src = if spread_fingers.contains(&k) {
            &open
        } else {
            &closed
        };
        let splay = long_finger_theta(k, MCP_SPLAY);
        t[splay] = src[splay];
    }
    clamped(t)
}

fn hidden_finger_keys() -> Keys {
    let n = still(neutral_theta());
    // About the camera's vertical axis = the forearm, as in the ball sequence: +90° shows the
    // index side edge-on (middle, ring and little finger behind it), −90° the little-finger side.
    // Seen edge-on, splay moves a finger along the line of sight, so the fingers behind spread
    // and close again without coming out from behind the front one.
    let turn = |deg: f64, theta| Motion {
        turn: [0.0, deg.to_radians(), 0.0],
        ..still(theta)
    };
    vec![
        (0.0, n),
        (0.12, turn(90.0, splayed(&[]))),
        (0.27, turn(90.0, splayed(&[1, 2, 3]))),
        (0.42, turn(90.0, splayed(&[]))),
        (0.5, n),
        (0.62, turn(-90.0, splayed(&[]))),
        (0.77, turn(-90.0, splayed(&[0, 1, 2]))),
        (0.9, turn(-90.0, splayed(&[]))),
        (1.0, n),
    ]
}

/// [`Sequence::Crossing`] for hand `hand` of the pair (0 = the left hand, which stays behind; 1 =
/// the right hand, which crosses in front). Offsets are in the script's frame: the left hand plays
/// them mirrored (x → −x), so +x moves either hand towards the other.
fn crossing_keys(hand: u64) -> Keys {
    let n = still(neutral_theta());
    let at = |x: f64, z: f64, theta, yaw: f64| Motion {
        offset: [x, 0.0, z],
        turn: [0.0, yaw.to_radians(), 0.0],
        ..still(theta)
    };
    if hand == 0 {
        vec![
            (0.0, n),
            (0.35, at(0.03, 0.02, neutral_theta(), 10.0)),
            (0.65, at(0.03, 0.02, adducted(), 10.0)),
            (1.0, n),
        ]
    } else {
        vec![
            (0.0, n),
            (0.35, at(0.2, -0.1, neutral_theta(), -15.0)),
            (0.5, at(0.22, -0.1, spread(), -15.0)),
            (0.65, at(0.2, -0.1, neutral_theta(), -15.0)),
            (1.0, n),
        ]
    }
}

/// Random plausible keys: a new pose about every 25 frames, neutral at both ends.
fn random_keys(frames: usize, rng: &mut Rng) -> Keys {
    let inner = (frames / 25).max(1);
    let mut motions = vec![still(neutral_theta())];
    for _ in 0..inner {
        motions.push(random_motion(rng));
    }
    motions.push(still(neutral_theta()));
    even(motions)
}

/// One random plausible pose: per finger a curl drives MCP, PIP and DIP together (as tendons
/// couple them), splay shrinks as the finger curls, the thumb moves within 60 % of its range.
pub fn random_motion(rng: &mut Rng) -> Motion {
    let base = rng.range(-0.1, 1.0);
    let mut theta = [0.0; NUM_ANATOMICAL];
    for k in 0..4 {
        let curl = (base + rng.range(-0.35, 0.35)).clamp(-0.15, 1.0);
        let open = 1.0 - curl.max(0.0);
        let fan = [-0.2, 0.0, 0.12, 0.25][k];
        let at = |offset| long_finger_theta(k, offset);
        theta[at(MCP_BEND)] = curl * 1.35 + rng.range(-0.1, 0.1);
        theta[at(MCP_SPLAY)] = fan * open * rng.range(0.0, 1.4) + rng.range(-0.05, 0.05);
        theta[at(PIP_BEND)] = 0.12 + curl.max(0.0) * 1.6 + rng.range(0.0, 0.15);
        theta[at(DIP_BEND)] = 0.6 * theta[at(PIP_BEND)] - 0.05 + rng.range(-0.1, 0.1);
    }
    for i in THUMB_THETA..NUM_ANATOMICAL {
        let (lo, hi) = ANATOMICAL_LIMITS[i];
        // The thumb's three bends (CMC, MCP, IP) rest a little flexed.
        let mid = if i == THUMB_THETA || i == THUMB_THETA + 3 || i == THUMB_THETA + 6 {
            0.25
        } else {
            0.0
        };
        theta[i] = mid + 0.3 * (hi - lo) * rng.range(-1.0, 1.0);
    }
    let angle = rng.range(0.0, 0.6);
    let axis = normalize_divided([rng.normal(), rng.normal(), rng.normal()]).unwrap_or([0.0, 1.0, 0.0]);
    Motion {
        theta: clamped(theta),
        turn: axis.map(|a| a * angle),
        offset: [
            rng.range(-0.04, 0.04),
            rng.range(-0.03, 0.03),
            rng.range(-0.05, 0.05),
        ],
        ball: 0.0,
    }
}

/// A sequence laid out over a number of frames, for one hand.
#[derive(Clone, Debug)]
pub struct Choreography {
    parts: Vec<Keys>,
    frames: usize,
    fps: f64,
    wobble_phase: [f64; 6],
}

impl Choreography {
    /// The script of `sequence` over `frames` frames at `fps`; `seed` and `hand` (0, 1) pick the
    /// random keys and the phases of the small global wobble that keeps the hand from being still.
    pub fn new(sequence: Sequence, frames: usize, fps: f64, seed: u64, hand: u64) -> Self {
        let mut rng = Rng::stream(seed, 0x5E0_0E4CE, hand);
        let frames = frames.max(1);
        let parts = match sequence {
            Sequence::Abduction => vec![abduction_keys()],
            Sequence::Hyperextension => vec![hyperextension_keys()],
            Sequence::Fist => vec![fist_keys()],
            Sequence::BallRotation => vec![ball_keys()],
            Sequence::Random => vec![random_keys(frames, &mut rng)],
            Sequence::HiddenFinger => vec![hidden_finger_keys()],
            Sequence::Crossing => vec![crossing_keys(hand)],
            Sequence::Tour => vec![
                abduction_keys(),
                hyperextension_keys(),
                fist_keys(),
                ball_keys(),
                random_keys(frames / 5, &mut rng),
            ],
        };
        let wobble_phase = std::array::from_fn(|_| rng.range(0.0, std::f64::consts::TAU));
        Choreography {
            parts,
            frames,
            fps: if fps > 0.0 { fps } else { 30.0 },
            wobble_phase,
        }
    }

    /// The number of frames the script is laid out over.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The motion at frame `index` (frames past the end hold the last pose).
    pub fn at(&self, index: usize) -> Motion {
        let s = if self.frames > 1 {
            (index as f64 / (self.frames - 1) as f64).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let n = self.parts.len().max(1);
        let part = ((s * n as f64).floor() as usize).min(n - 1);
        let local = s * n as f64 - part as f64;
        let mut m = self
            .parts
            .get(part)
            .map_or_else(|| still(neutral_theta()), |k| ease(k, local));
        // A slow wobble (seconds, not phase: the same speed whatever the frame count).
        let t = index as f64 / self.fps;
        let p = &self.wobble_phase;
        let wave = |f: f64, ph: f64| (std::f64::consts::TAU * f * t + ph).sin();
        m.turn[0] += 0.08 * wave(0.23, p[0]);
        m.turn[1] += 0.08 * wave(0.17, p[1]);
        m.turn[2] += 0.06 * wave(0.29, p[2]);
        m.offset[0] += 0.012 * wave(0.13, p[3]);
        m.offset[1] += 0.010 * wave(0.19, p[4]);
        m.offset[2] += 0.015 * wave(0.11, p[5]);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sequence_stays_within_limits_and_is_continuous() {
        for name in SEQUENCE_NAMES {
            let Some(seq) = Sequence::from_name(name) else {
                panic!("unknown {name}");
            };
            let c = Choreography::new(seq, 300, 30.0, 7, 0);
            let mut prev = c.at(0);
            for i in 0..300 {
                let m = c.at(i);
                for (k, (&x, (lo, hi))) in m.theta.iter().zip(ANATOMICAL_LIMITS).enumerate() {
                    assert!(x >= lo - 1e-12 && x <= hi + 1e-12, "{name} frame {i} θ{k} = {x}");
                }
                let jump = m
                    .theta
                    .iter()
                    .zip(&prev.theta)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(jump < 0.25, "{name} frame {i}: jump {jump}");
                prev = m;
            }
        }
    }
}
