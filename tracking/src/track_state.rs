//! Per-hand state across frames for the refine stage: the sequence's shape estimate β, which
//! converges as confident frames accumulate, and how long the hand has been tracked.
//!
//! Shape policy: β is optimised only on frames with at least `min_matches` 3D matches (otherwise it
//! stays at the accumulated estimate). After each such frame that is not lost, the accumulated
//! estimate takes the running mean of the per-frame β, and the temporal term pulls the next frame's
//! β towards it with weight w_β·min(frames, cap): the more frames agree, the stiffer the shape, so
//! β converges over the sequence while early frames can still move it.
//!
//! Also the two conversions between Ω and the [`HandState`] message.

use crate::energy::{EnergyError, HandContext};
use sharpy_hand::{HandParams, NUM_BETAS, PerSide, Side};
use sharpy_messages::{HandState, PoseAndShape, TrackStatus};

/// How the shape estimate accumulates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapePolicy {
    /// Minimum 3D matches for a frame to update β.
    pub min_matches: usize,
    /// Cap on the confidence multiplier of the β temporal term.
    pub max_confidence: f64,
}

impl Default for ShapePolicy {
    fn default() -> Self {
        Self {
            min_matches: 200,
            max_confidence: 50.0,
        }
    }
}

/// The accumulated shape of one hand.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ShapeEstimate {
    /// Running mean of the per-frame β over the confident frames.
    pub betas: [f64; NUM_BETAS],
    /// Confident frames so far.
    pub frames: u32,
}

impl ShapeEstimate {
    /// The multiplier of the β temporal weight: the number of confident frames, capped.
    pub fn confidence(&self, policy: &ShapePolicy) -> f64 {
        (self.frames as f64).min(policy.max_confidence)
    }

    /// The reference for the β temporal term, `None` before the first confident frame.
    pub fn reference(&self, policy: &ShapePolicy) -> Option<([f64; NUM_BETAS], f64)> {
        (self.frames > 0).then(|| (self.betas, self.confidence(policy)))
    }

    /// Folds one frame's β into the running mean.
    pub fn update(&mut self, betas: &[f64; NUM_BETAS]) {
        self.frames = self.frames.saturating_add(1);
        let k = 1.0 / self.frames as f64;
        for (m, b) in self.betas.iter_mut().zip(betas) {
            *m += k * (b - *m);
        }
    }
}

/// What the refine stage remembers about one hand.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TrackState {
    /// The sequence's shape estimate (kept when tracking is lost: the person is the same).
    pub shape: ShapeEstimate,
    /// Consecutive frames tracked (0 after a loss or an absence).
    pub frames_tracked: u64,
}

/// The states of both hands, indexed by side (no hash map: fixed order, deterministic).
pub type Tracks = PerSide<TrackState>;

/// Ω of a state (missing or short vectors read as zeros).
pub fn hand_params_of(s: &HandState) -> HandParams {
    let mut p = HandParams {
        rot: s.pose.global_rot,
        trans: s.pose.trans,
        ..HandParams::default()
    };
    for (d, v) in p.theta.iter_mut().zip(&s.pose.pose_anatomical) {
        *d = *v;
    }
    for (d, v) in p.betas.iter_mut().zip(&s.pose.betas) {
        *d = *v;
    }
    p
}

/// The state of Ω: both pose parameterisations, keypoints and the posed mesh.
pub fn hand_state_of(
    hand: &HandContext,
    p: &HandParams,
    status: TrackStatus,
    side: Side,
) -> Result<HandState, EnergyError> {
    let mano = hand.skinner.hand_to_mano(p)?;
    let mut skin = hand.skinner.output();
    hand.skinner.forward(&mano, &mut skin);
    Ok(HandState {
        side,
        status,
        pose: PoseAndShape {
            pose_axis_angle: mano.pose,
            pose_anatomical: p.theta,
            global_rot: p.rot,
            trans: p.trans,
            betas: p.betas,
        },
        keypoints: skin.keypoints,
        vertices: skin.vertices.iter().map(|v| v.map(|x| x as f32)).collect(),
        energy: 0.0,
        iterations: 0,
        num_matches: 0,
    })
}
