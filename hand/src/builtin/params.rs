//! Proportions of the built-in hand (metres, in a wrist frame) and how each of the ten shape
//! coefficients β perturbs them; the cage is generated from these numbers alone.

use sharpy_core::Finger;

/// The long fingers as the cage lays them across the palm, ulnar to radial: the order of the
/// per-finger arrays below and of the cage's chains.
pub(crate) const CAGE_ORDER: [Finger; 4] = [Finger::Little, Finger::Ring, Finger::Middle, Finger::Index];
/// The index finger's place in [`CAGE_ORDER`].
pub(crate) const INDEX: usize = 3;

/// MANO joint indices (MCP, PIP, DIP) of each long finger, in [`CAGE_ORDER`].
pub(crate) const FINGER_JOINTS: [[usize; 3]; 4] = [
    CAGE_ORDER[0].mano_joints(),
    CAGE_ORDER[1].mano_joints(),
    CAGE_ORDER[2].mano_joints(),
    CAGE_ORDER[3].mano_joints(),
];
/// MANO joint indices of the thumb (CMC, MCP, IP).
pub(crate) const THUMB_JOINTS: [usize; 3] = Finger::Thumb.mano_joints();

/// Geometry of the right hand in the "wrist frame": `d` distal distance (= −x in MANO), `z`
/// radial (thumb side), `y` dorsal. All lengths in metres, angles in radians.
#[derive(Clone, Debug)]
pub(crate) struct Proportions {
    /// Uniform scale about the wrist joint.
    pub scale: f64,
    /// Half-width of the palm cage at the knuckles scales with this factor (1 = default).
    pub palm_width: f64,
    /// Factor on every palm length along `d` (wrist → MCP joints).
    pub palm_length: f64,
    /// Factor on the phalanx lengths of index, middle, ring and pinky.
    pub finger_length: f64,
    /// Factor on the radii of all finger and thumb cross-sections.
    pub finger_thickness: f64,
    /// Factor on the thumb's metacarpal and phalanx lengths.
    pub thumb_length: f64,
    /// Relative index-vs-ring length: index ×(1 + r), ring ×(1 − r).
    pub index_ring: f64,
    /// Factor on the pinky's phalanx lengths.
    pub pinky_length: f64,
    /// Factor on the palm's thickness (dorsal–palmar).
    pub palm_thickness: f64,
    /// Extra fan angle between neighbouring fingers (rad), positive spreads them.
    pub spread: f64,
}

impl Default for Proportions {
    fn default() -> Self {
        Proportions {
            scale: 1.0,
            palm_width: 1.0,
            palm_length: 1.0,
            finger_length: 1.0,
            finger_thickness: 1.0,
            thumb_length: 1.0,
            index_ring: 0.0,
            pinky_length: 1.0,
            palm_thickness: 1.0,
            spread: 0.0,
        }
    }
}

/// How much one unit of each β moves the proportions (β ~ N(0, 1) as in MANO).
pub(crate) const BETA_STEP: [f64; 10] = [
    0.05,  // 0 overall size: +5 % per unit
    0.05,  // 1 palm width: +5 %
    0.05,  // 2 palm length: +5 %
    0.05,  // 3 finger length (index..pinky): +5 %
    0.06,  // 4 finger thickness: +6 %
    0.06,  // 5 thumb length: +6 %
    0.03,  // 6 index longer / ring shorter: ±3 %
    0.06,  // 7 pinky length: +6 %
    0.07,  // 8 palm thickness: +7 %
    0.035, // 9 finger spread: +0.035 rad between neighbours
];

impl Proportions {
    /// The default proportions moved by `amount` units along shape direction `k`.
    pub(crate) fn with_beta(k: usize, amount: f64) -> Proportions {
        let mut p = Proportions::default();
        let s = BETA_STEP[k] * amount;
        match k {
            0 => p.scale += s,
            1 => p.palm_width += s,
            2 => p.palm_length += s,
            3 => p.finger_length += s,
            4 => p.finger_thickness += s,
            5 => p.thumb_length += s,
            6 => p.index_ring += s,
            7 => p.pinky_length += s,
            8 => p.palm_thickness += s,
            _ => p.spread += s,
        }
        p
    }
}

/// Per-finger base data of the default right hand (PINKY..INDEX).
pub(crate) struct FingerSpec {
    /// MCP joint centre (d, z, y).
    pub mcp: [f64; 3],
    /// Rest fan angle toward +z (rad).
    pub fan: f64,
    /// Lengths MCP→PIP, PIP→DIP, DIP→tip.
    pub lengths: [f64; 3],
    /// Half-width (z) of the cross-section at the PIP joint; other stations scale from it.
    pub radius: f64,
}

/// Adult (male, ~18.5 cm) long-finger data; lengths after Buryanov & Kotiuk (2010) rounded.
pub(crate) const FINGERS: [FingerSpec; 4] = [
    FingerSpec {
        mcp: [0.0775, -0.0310, 0.001],
        fan: -0.09,
        lengths: [0.0330, 0.0200, 0.0200],
        radius: 0.0082,
    },
    FingerSpec {
        mcp: [0.0855, -0.0105, 0.002],
        fan: -0.035,
        lengths: [0.0415, 0.0270, 0.0225],
        radius: 0.0090,
    },
    FingerSpec {
        mcp: [0.0890, 0.0095, 0.002],
        fan: 0.0,
        lengths: [0.0445, 0.0285, 0.0235],
        radius: 0.0094,
    },
    FingerSpec {
        mcp: [0.0855, 0.0295, 0.001],
        fan: 0.04,
        lengths: [0.0400, 0.0245, 0.0220],
        radius: 0.0091,
    },
];
