//! Per-hand state across frames for the refine stage: the sequence's shape estimate β, which
//! converges as confident frames accumulate, and how long the hand has been tracked.
//!
//! Shape policy: β is optimised only on frames with at least `min_matches` 3D matches (otherwise it
//! stays at the accumulated estimate). After each such frame that is not lost, the accumulated
//! estimate takes the running mean of the per-frame β, and the temporal term pulls the next frame's
//! β towards it with weight w_β·min(frames, cap): the more frames agree, the stiffer the shape, so
//! β converges over the sequence while early frames can still move it.

use sharpy_hand::{NUM_BETAS, PerSide};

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
