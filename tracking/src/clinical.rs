//! Hand-function measures from a fitted hand (paper §6.1): finger abduction against the middle
//! finger in the palm plane, MCP/PIP/DIP flexion, the 3-frame uncertainty filter and statistics.
//!
//! Everything works on the 21 keypoints (manopth order: wrist, thumb CMC/MCP/IP/tip, then index,
//! middle, ring, pinky MCP/PIP/DIP/tip), so the same code gives the estimate and, from the
//! ground-truth keypoints, the truth "computed the same way".
//!
//! Definitions (degrees):
//! - Palm plane: through the wrist, index MCP and pinky MCP keypoints; its normal `n` is oriented
//!   to the back of the hand (dorsal), which makes it independent of the side.
//! - **Abduction** of finger f: the angle between the projections onto the palm plane of its
//!   MCP→PIP segment (thumb: MCP→IP) and of the middle finger's MCP→PIP segment, signed positive
//!   away from the middle finger (index and thumb towards the thumb side, ring and pinky towards the
//!   little-finger side). The middle finger's own abduction is measured against the palm's axis
//!   (wrist → middle MCP), positive towards the thumb side (radial deviation).
//! - **Flexion** at a joint: the signed angle from the proximal bone to the distal bone about the
//!   finger's bend axis `k = normalize(n × d)`, `d` the finger's MCP→PIP direction projected onto the
//!   palm plane; positive = towards the palm. MCP: wrist→MCP vs MCP→PIP (thumb: CMC→MCP vs MCP→IP);
//!   PIP: MCP→PIP vs PIP→DIP (thumb: the IP joint, MCP→IP vs IP→tip); DIP: PIP→DIP vs DIP→tip (no
//!   thumb DIP). **Hyperextension** is negative MCP flexion (reported as `mcp_flexion < 0`).

use serde::Serialize;
use sharpy_core::Finger;
use sharpy_core::counts::{NUM_KEYPOINTS, NUM_LABELS};
use sharpy_core::vec3::{cross, dot, normalize_divided, sub};
use sharpy_hand::segments::{FINGER_NAMES, NUM_FINGERS, label};
use sharpy_messages::Side;

/// The measures, in CSV order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// Abduction against the middle finger, in the palm plane.
    Abduction,
    /// MCP flexion (negative: hyperextension); thumb MCP.
    McpFlexion,
    /// PIP flexion; the thumb's IP joint.
    PipFlexion,
    /// DIP flexion (not for the thumb).
    DipFlexion,
}

impl Measure {
    /// All measures.
    pub const ALL: [Measure; 4] = [
        Measure::Abduction,
        Measure::McpFlexion,
        Measure::PipFlexion,
        Measure::DipFlexion,
    ];

    /// Name as written in the CSV.
    pub fn name(self) -> &'static str {
        match self {
            Measure::Abduction => "abduction",
            Measure::McpFlexion => "mcp_flexion",
            Measure::PipFlexion => "pip_flexion",
            Measure::DipFlexion => "dip_flexion",
        }
    }
}

/// Keypoints of finger f base to tip: (MCP, PIP, DIP, tip); thumb (CMC, MCP, IP, tip).
fn chain(f: usize) -> [usize; 4] {
    Finger::from_index(f).map_or([0; 4], Finger::keypoints)
}

/// The wrist keypoint.
const WRIST: usize = 0;

type V3 = [f64; 3];

fn project(a: V3, n: V3) -> V3 {
    let d = dot(a, n);
    [a[0] - d * n[0], a[1] - d * n[1], a[2] - d * n[2]]
}

/// The palm frame of a hand: dorsal normal and the radial (thumb-side) direction in the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PalmFrame {
    /// Unit normal of the palm plane, pointing out of the back of the hand.
    pub normal: V3,
    /// Unit direction in the plane from the pinky MCP towards the index MCP (thumb side).
    pub radial: V3,
}

impl PalmFrame {
    /// The palm frame from the keypoints; `None` when wrist, index and pinky MCP are collinear.
    ///
    /// The dorsal side is the one the thumb is not on: for any hand the thumb CMC lies a little
    /// towards the palm, but that is fragile; instead the orientation uses the side: MANO's right
    /// hand has `(index − wrist) × (pinky − wrist)` pointing palmar (y down in its rest frame),
    /// a mirrored left hand the other way.
    pub fn new(kp: &[V3; NUM_KEYPOINTS], side: Side) -> Option<PalmFrame> {
        let (w, i, p) = (kp[WRIST], kp[chain(1)[0]], kp[chain(4)[0]]);
        let c = cross(sub(i, w), sub(p, w));
        let sign = match side {
            Side::Right => -1.0,
            Side::Left => 1.0,
        };
        let normal = normalize_divided([sign * c[0], sign * c[1], sign * c[2]])?;
        let radial = normalize_divided(project(sub(i, p), normal))?;
        Some(PalmFrame { normal, radial })
    }
}

/// Signed angle (degrees) from `a` to `b`, both projected onto the plane ⊥ `axis`, positive
/// counter-clockwise about `axis`.
fn signed_angle(a: V3, b: V3, axis: V3) -> Option<f64> {
    let (a, b) = (
        normalize_divided(project(a, axis))?,
        normalize_divided(project(b, axis))?,
    );
    Some(dot(cross(a, b), axis).atan2(dot(a, b)).to_degrees())
}

/// Abduction (degrees) of every finger (thumb first); `None` where the geometry is degenerate.
pub fn abduction(kp: &[V3; NUM_KEYPOINTS], side: Side) -> [Option<f64>; NUM_FINGERS] {
    let Some(frame) = PalmFrame::new(kp, side) else {
        return [None; NUM_FINGERS];
    };
    let n = frame.normal;
    // Thumb: MCP→IP (its keypoints 1→2); fingers: MCP→PIP (0→1).
    let seg = |f: usize| {
        let c = chain(f);
        if f == 0 {
            sub(kp[c[2]], kp[c[1]])
        } else {
            sub(kp[c[1]], kp[c[0]])
        }
    };
    let middle = seg(2);
    // A rotation about n by +angle moves a vector towards radial iff (ref × radial)·n > 0.
    let towards_radial = |reference: V3| {
        let r = project(reference, n);
        if dot(cross(r, frame.radial), n) >= 0.0 {
            1.0
        } else {
            -1.0
        }
    };
    std::array::from_fn(|f| {
        if f == 2 {
            let axis = sub(kp[chain(2)[0]], kp[WRIST]);
            let a = signed_angle(axis, middle, n)?;
            return Some(a * towards_radial(axis));
        }
        let a = signed_angle(middle, seg(f), n)?;
        // Positive away from the middle finger: thumb-side fingers towards radial, others away.
        let away = if f <= 1 { 1.0 } else { -1.0 };
        Some(a * towards_radial(middle) * away)
    })
}

/// Flexion (degrees) of finger f at its three joints (MCP, PIP, DIP; thumb: MCP, IP, `None`).
pub fn flexion(kp: &[V3; NUM_KEYPOINTS], side: Side, finger: usize) -> [Option<f64>; 3] {
    let Some(frame) = PalmFrame::new(kp, side) else {
        return [None; 3];
    };
    if finger >= NUM_FINGERS {
        return [None; 3];
    }
    let n = frame.normal;
    // Bones base to tip: the metacarpal (wrist→MCP; thumb CMC→MCP) then the phalanges.
    let c = chain(finger);
    let (pts, count) = if finger == 0 {
        ([kp[c[0]], kp[c[1]], kp[c[2]], kp[c[3]], kp[c[3]]], 2)
    } else {
        ([kp[WRIST], kp[c[0]], kp[c[1]], kp[c[2]], kp[c[3]]], 3)
    };
    let bones: [V3; 4] = std::array::from_fn(|b| sub(pts[b + 1], pts[b]));
    // Bend axis from the finger's proximal phalanx in the palm plane; positive rotation about
    // k = n × d turns d towards −n (the palm), i.e. flexion is positive.
    let Some(d) = normalize_divided(project(bones[1], n)).or_else(|| normalize_divided(project(bones[0], n)))
    else {
        return [None; 3];
    };
    let Some(k) = normalize_divided(cross(n, d)) else {
        return [None; 3];
    };
    std::array::from_fn(|j| {
        if j >= count {
            return None;
        }
        signed_angle(bones[j], bones[j + 1], k)
    })
}

/// All measures of one hand: `(finger, measure, degrees)`, `None` degrees where undefined.
pub fn measures(kp: &[V3; NUM_KEYPOINTS], side: Side) -> Vec<(usize, Measure, Option<f64>)> {
    let abd = abduction(kp, side);
    let mut out = Vec::with_capacity(4 * NUM_FINGERS);
    for (f, &a) in abd.iter().enumerate() {
        out.push((f, Measure::Abduction, a));
        let flex = flexion(kp, side, f);
        out.push((f, Measure::McpFlexion, flex[0]));
        out.push((f, Measure::PipFlexion, flex[1]));
        if f != 0 {
            out.push((f, Measure::DipFlexion, flex[2]));
        }
    }
    out
}

/// Finger name (thumb, index, middle, ring, pinky).
pub fn finger_name(f: usize) -> &'static str {
    FINGER_NAMES.get(f).copied().unwrap_or("?")
}

/// The segment labels a measure of finger f depends on: its three finger segments, plus the middle
/// finger's for abduction (the reference direction).
pub fn dependent_segments(finger: usize, measure: Measure) -> Vec<u8> {
    let mut v: Vec<u8> = (1..=3).map(|s| label(finger, s)).collect();
    if measure == Measure::Abduction && finger != 2 {
        v.extend((1..=3).map(|s| label(2, s)));
    }
    v
}

/// How the filter reads the paper's rule (§6.1): "filter out all measurements, in which one of the
/// respective finger segments is marked as uncertain within three consecutive frames".
///
/// The sentence has two readings:
/// - [`FilterRule::AnyInWindow`] (the default): discard when a segment was uncertain in *any* of the
///   last `window` frames (the current one included) — every flagged frame is discarded, and so are
///   the `window − 1` frames after it, while the fit recovers;
/// - [`FilterRule::AllInWindow`]: discard only when a segment was uncertain in *all* of the last
///   `window` consecutive frames — a debounce, an isolated flag (one or two frames) is ignored.
///
/// `AnyInWindow` is the default because it is the only reading consistent with the paper's figure
/// (caption of its Fig. 4: "unobserved or error-prone poses are listed as disconnected grey dots",
/// i.e. every flagged pose is discarded, which `AllInWindow` would not do for the first two frames
/// of a run) and it is what the issue specifies ("uncertain within the last 3 frames").
/// The word "consecutive" does lean towards `AllInWindow`, hence the option.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterRule {
    /// Uncertain in at least one of the last `window` frames → discarded.
    #[default]
    AnyInWindow,
    /// Uncertain in every one of the last `window` frames → discarded.
    AllInWindow,
}

impl FilterRule {
    /// Both rules.
    pub const ALL: [FilterRule; 2] = [FilterRule::AnyInWindow, FilterRule::AllInWindow];
}

sharpy_core::choice_names!(FilterRule {
    AnyInWindow => "any_in_window",
    AllInWindow => "all_in_window",
});

/// The paper's filter (§6.1) over a window of frames (the paper: 3), by default a measurement is
/// discarded when one of its segments was uncertain in any of the last `window` frames (the current
/// one included); see [`FilterRule`] for the other reading. Feed one frame at a time.
#[derive(Clone, Debug)]
pub struct ValidityFilter {
    window: usize,
    rule: FilterRule,
    /// Per segment: frames since it was last uncertain (`usize::MAX` = never).
    since: [usize; NUM_LABELS],
    /// Per segment: length of the current run of uncertain frames (0 when certain now).
    run: [usize; NUM_LABELS],
}

impl ValidityFilter {
    /// A filter over `window` frames with the default rule ([`FilterRule::AnyInWindow`]).
    pub fn new(window: usize) -> Self {
        Self::with_rule(window, FilterRule::default())
    }

    /// A filter over `window` frames with `rule`.
    pub fn with_rule(window: usize, rule: FilterRule) -> Self {
        Self {
            window: window.max(1),
            rule,
            since: [usize::MAX; NUM_LABELS],
            run: [0; NUM_LABELS],
        }
    }

    /// The rule.
    pub fn rule(&self) -> FilterRule {
        self.rule
    }

    /// Advances one frame with this frame's per-segment flags (`None`: no verdict this frame, which
    /// counts as certain).
    pub fn push(&mut self, uncertain: Option<&[bool]>) {
        for (l, (s, r)) in self.since.iter_mut().zip(self.run.iter_mut()).enumerate() {
            let now = uncertain.and_then(|u| u.get(l)).copied().unwrap_or(false);
            *s = if now { 0 } else { s.saturating_add(1) };
            *r = if now { r.saturating_add(1) } else { 0 };
        }
    }

    /// Whether `segments` pass the rule within the window (after the last `push`).
    pub fn valid(&self, segments: &[u8]) -> bool {
        segments.iter().all(|&l| {
            let l = l as usize;
            match self.rule {
                FilterRule::AnyInWindow => self.since.get(l).is_none_or(|&s| s >= self.window),
                FilterRule::AllInWindow => self.run.get(l).is_none_or(|&r| r < self.window),
            }
        })
    }
}

/// Running mean and variance (Welford), of all and of the valid measurements.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Moments {
    /// Count.
    pub n: u64,
    /// Mean.
    pub mean: f64,
    m2: f64,
}

impl Moments {
    /// Adds a value.
    pub fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    /// Sample variance (n − 1 in the denominator); `None` below 2 values.
    pub fn variance(&self) -> Option<f64> {
        (self.n >= 2).then(|| self.m2 / (self.n - 1) as f64)
    }
}

/// Statistics of one angle over a sequence: the paper's unfiltered vs filtered comparison, and the
/// error against the truth where known.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct AngleStats {
    /// All measurements.
    pub all: Moments,
    /// Valid (kept by the filter) measurements.
    pub valid: Moments,
    /// |estimate − truth| over all measurements with a truth.
    pub abs_error_all: Moments,
    /// |estimate − truth| over the valid ones.
    pub abs_error_valid: Moments,
    /// (estimate − truth)² over the valid ones (for the RMS error).
    pub sq_error_valid: Moments,
    /// (estimate − truth)² over the measurements the ideal filter keeps ([`AngleStats::add_ideal`]).
    pub sq_error_ideal: Moments,
}

impl AngleStats {
    /// Adds one measurement.
    pub fn add(&mut self, degrees: f64, valid: bool, truth: Option<f64>) {
        self.all.add(degrees);
        let err = truth.map(|t| (degrees - t).abs());
        if let Some(e) = err {
            self.abs_error_all.add(e);
        }
        if valid {
            self.valid.add(degrees);
            if let Some(e) = err {
                self.abs_error_valid.add(e);
                self.sq_error_valid.add(e * e);
            }
        }
    }

    /// Counts a measurement that the ideal filter (ground-truth visibility, same window rule)
    /// keeps, with its truth.
    pub fn add_ideal(&mut self, degrees: f64, truth: f64) {
        self.sq_error_ideal.add((degrees - truth).powi(2));
    }

    /// RMS error (degrees) of the kept measurements against the truth.
    pub fn rms_valid(&self) -> Option<f64> {
        (self.sq_error_valid.n > 0).then(|| self.sq_error_valid.mean.sqrt())
    }

    /// RMS error (degrees) of the ideal filter's kept measurements against the truth.
    pub fn rms_ideal(&self) -> Option<f64> {
        (self.sq_error_ideal.n > 0).then(|| self.sq_error_ideal.mean.sqrt())
    }

    /// The filter target against the ideal filter: the kept measurements' RMS error at most
    /// 1.5× the ideal filter's plus 0.5°, keeping at least 80 % as many measurements (with a
    /// truth) as it keeps. `None` when the ideal filter kept nothing.
    pub fn meets_ideal_target(&self) -> Option<bool> {
        let ideal = self.rms_ideal()?;
        let kept_enough = self.sq_error_valid.n as f64 >= 0.8 * self.sq_error_ideal.n as f64;
        Some(kept_enough && self.rms_valid().is_some_and(|r| r <= 1.5 * ideal + 0.5))
    }
    /// Fraction of measurements kept.
    pub fn kept(&self) -> f64 {
        if self.all.n == 0 {
            0.0
        } else {
            self.valid.n as f64 / self.all.n as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::AngleStats;

    #[test]
    fn the_ideal_target_bounds_error_and_count() {
        let mut s = AngleStats::default();
        // Ideal keeps 10 measurements with 1° error; ours 8 with 2° error: 2 ≤ 1.5·1 + 0.5.
        for _ in 0..10 {
            s.add_ideal(11.0, 10.0);
        }
        for _ in 0..8 {
            s.add(12.0, true, Some(10.0));
        }
        assert_eq!(s.meets_ideal_target(), Some(true));
        // One more kept with a large error breaks the RMS bound.
        s.add(20.0, true, Some(10.0));
        assert_eq!(s.meets_ideal_target(), Some(false));
        // Keeping fewer than 80 % as many fails even with no error.
        let mut few = AngleStats::default();
        for _ in 0..10 {
            few.add_ideal(11.0, 10.0);
        }
        for _ in 0..7 {
            few.add(10.0, true, Some(10.0));
        }
        assert_eq!(few.meets_ideal_target(), Some(false));
        assert_eq!(AngleStats::default().meets_ideal_target(), None);
    }
}
