//! The control cage of the built-in hand: a palm "box" of cross-section rings with four hexagonal
//! ports at its distal face and one on its radial side, each extruded into a finger tube.

use super::params::{FINGERS, INDEX, Proportions};
use sharpy_core::vec3::{add, cross, dot, normalize_or_zero, scale, sub};

/// Number of cage vertices around a finger (hexagonal cross-sections).
const RING: usize = 6;
/// Columns of the palm's dorsal and palmar rows (two per finger plus one).
const COLS: usize = 9;
/// Palm stations along the hand (wrist cap .. knuckles).
const STATIONS: usize = 7;
/// A closed cubic B-spline through a regular hexagon shrinks to 0.83 of its radius: cage rings
/// are enlarged by the inverse so that the limit surface has the intended radius.
const HEX_LIMIT: f64 = 0.83;

/// Chain index of the thumb in membership vectors (0..3 are the long fingers in `CAGE_ORDER`).
pub(crate) const THUMB: usize = 4;

/// The cage and everything the later stages need to know about it.
pub(crate) struct Cage {
    /// Cage vertices in MANO coordinates (x = −distal, y = dorsal, z = radial for a right hand).
    pub verts: Vec<[f64; 3]>,
    /// Closed polygon faces, counter-clockwise seen from outside.
    pub faces: Vec<Vec<u32>>,
    /// Per cage vertex: membership in the chains of `CAGE_ORDER`, then the thumb (sums to 1).
    pub membership: Vec<[f64; 5]>,
    /// Cap face of each digit, in the chain order of `CAGE_ORDER`, then the thumb.
    pub cap_faces: [usize; 5],
    /// Intended joint centres (MANO order).
    pub joints: [[f64; 3]; 16],
    /// Direction of the bone leaving each joint (unit), used for blending and pose correctives.
    pub bone_dirs: [[f64; 3]; 16],
}

/// MANO coordinates from the wrist frame (distal d, radial z, dorsal y).
fn mano(d: f64, z: f64, y: f64) -> [f64; 3] {
    [-d, y, z]
}

/// One cross-section ring of a digit: centre, axis, dorsal ("nail") direction, half-sizes.
struct Section {
    centre: [f64; 3],
    axis: [f64; 3],
    up: [f64; 3],
    half_width: f64,
    half_height: f64,
    /// Extra distal offset of the palmar side (the finger's palmar crease lies distal of the
    /// dorsal knuckle), full at the palmar-most vertex.
    tilt: f64,
}

impl Section {
    /// The six cage vertices at angles −150°, −90°, …, 150° from the lateral axis toward `up`;
    /// `lateral = up × axis` makes this order counter-clockwise seen from the tip.
    fn vertices(&self) -> [[f64; 3]; RING] {
        let up = normalize_or_zero(sub(self.up, scale(self.axis, dot(self.up, self.axis))));
        let lat = cross(up, self.axis);
        std::array::from_fn(|i| {
            let th = (-150.0 + 60.0 * i as f64).to_radians();
            let a = self.half_width / HEX_LIMIT * th.cos();
            let b = self.half_height / HEX_LIMIT * th.sin();
            let shift = scale(self.axis, self.tilt * 0.5 * (1.0 - th.sin()));
            add(add(self.centre, shift), add(scale(lat, a), scale(up, b)))
        })
    }
}

struct Builder {
    verts: Vec<[f64; 3]>,
    faces: Vec<Vec<u32>>,
    membership: Vec<[f64; 5]>,
}

impl Builder {
    fn push(&mut self, p: [f64; 3], m: [f64; 5]) -> u32 {
        self.verts.push(p);
        self.membership.push(m);
        (self.verts.len() - 1) as u32
    }

    /// Replaces face `face` by a tube through `sections` and a cap (the last section), keeping
    /// the mesh closed: side quads (A[i], A[i+1], B[i+1], B[i]) face outward for a CCW port.
    fn extrude(&mut self, face: usize, sections: &[Section], chain: usize) {
        let port = self.faces[face].clone();
        let first = sections[0].vertices();
        // Rotate the port loop so that its vertex i lies in the direction of ring vertex i.
        let centre = scale(
            port.iter()
                .fold([0.0; 3], |acc, &v| add(acc, self.verts[v as usize])),
            1.0 / port.len() as f64,
        );
        let ring_centre = sections[0].centre;
        let best_shift = (0..RING)
            .max_by(|&a, &b| {
                let score = |s: usize| -> f64 {
                    (0..RING)
                        .map(|i| {
                            let pv =
                                normalize_or_zero(sub(self.verts[port[(i + s) % RING] as usize], centre));
                            let rv = normalize_or_zero(sub(first[i], ring_centre));
                            dot(pv, rv)
                        })
                        .sum()
                };
                score(a).total_cmp(&score(b))
            })
            .unwrap_or(0);
        let mut prev: Vec<u32> = (0..RING).map(|i| port[(i + best_shift) % RING]).collect();
        let mut m = [0.0; 5];
        m[chain] = 1.0;
        for sec in sections {
            let ring: Vec<u32> = sec.vertices().iter().map(|&p| self.push(p, m)).collect();
            for i in 0..RING {
                let j = (i + 1) % RING;
                self.faces.push(vec![prev[i], prev[j], ring[j], ring[i]]);
            }
            prev = ring;
        }
        self.faces[face] = prev;
    }
}

/// Builds the cage for the given proportions (one topology for all of them).
pub(crate) fn build_cage(p: &Proportions) -> Cage {
    let mut b = Builder {
        verts: Vec::new(),
        faces: Vec::new(),
        membership: Vec::new(),
    };
    let (pw, pl, pt) = (p.palm_width, p.palm_length, p.palm_thickness);

    // Finger layout: MCP centres, fan angles, lengths, radii.
    let mut mcp = [[0.0; 3]; 4];
    let mut fan = [0.0; 4];
    let mut lengths = [[0.0; 3]; 4];
    for (k, f) in FINGERS.iter().enumerate() {
        mcp[k] = [f.mcp[0] * pl, f.mcp[1] * pw, f.mcp[2] * pt];
        fan[k] = f.fan + p.spread * (k as f64 - 1.5);
        let factor = match k {
            0 => p.finger_length * p.pinky_length,
            1 => p.finger_length * (1.0 - p.index_ring),
            INDEX => p.finger_length * (1.0 + p.index_ring),
            _ => p.finger_length,
        };
        lengths[k] = f.lengths.map(|l| l * factor);
    }

    // Palm stations: (d, half-width, half-thickness) for the wrist cap .. the distal pad ring.
    let stations: [(f64, f64, f64); STATIONS - 1] = [
        (-0.026, 0.0285, 0.0172),
        (0.000, 0.0305, 0.0162),
        (0.026, 0.0360, 0.0153),
        (0.050, 0.0410, 0.0146),
        (0.064, 0.0435, 0.0142),
        // Pre-knuckle ring: follows the knuckle arc 11 mm proximal of it (d set per column).
        (f64::NAN, 0.0440, 0.0138),
    ];
    // Columns at the knuckles: finger centres at odd columns, webs at even ones.
    let mut knuckle_z = [0.0; COLS];
    for k in 0..4 {
        knuckle_z[2 * k + 1] = mcp[k][1];
    }
    for k in 1..4 {
        knuckle_z[2 * k] = 0.5 * (mcp[k - 1][1] + mcp[k][1]);
    }
    knuckle_z[0] = mcp[0][1] - 0.0125 * pw;
    knuckle_z[COLS - 1] = mcp[3][1] + 0.0135 * pw;

    let column_membership = |c: usize| -> [f64; 5] {
        let mut m = [0.0; 5];
        if c % 2 == 1 {
            m[c / 2] = 1.0;
        } else if c == 0 {
            m[0] = 1.0;
        } else if c == COLS - 1 {
            m[INDEX] = 1.0;
        } else {
            m[c / 2 - 1] = 0.5;
            m[c / 2] = 0.5;
        }
        m
    };
    // top[s][c], bottom[s][c]
    let mut top = [[0u32; COLS]; STATIONS];
    let mut bottom = [[0u32; COLS]; STATIONS];
    for s in 0..STATIONS {
        for c in 0..COLS {
            let u = c as f64 / (COLS - 1) as f64 * 2.0 - 1.0;
            let (d_top, d_bot, z, y_top, y_bot);
            // Knuckle line, tilted: the palmar pad reaches further than the dorsal knuckles.
            let (k_lo, k_hi) = if c % 2 == 1 {
                (c / 2, c / 2)
            } else if c == 0 {
                (0, 0)
            } else if c == COLS - 1 {
                (3, 3)
            } else {
                (c / 2 - 1, c / 2)
            };
            let dm = 0.5 * (mcp[k_lo][0] + mcp[k_hi][0]);
            if s < STATIONS - 1 {
                let (d, hw, ht) = stations[s];
                let hw = hw * pw;
                let ht = ht * pt;
                // Toward the knuckles the columns follow the fingers; near the wrist they are even.
                let blend = [0.0, 0.0, 0.0, 0.0, 0.6, 1.0][s];
                let even = u * hw;
                let zz = even * (1.0 - blend) + knuckle_z[c] * 1.02 * blend;
                // Dorsum arched across the width; palm flatter.
                let arch = 1.0 - u * u;
                let yt = ht * (0.66 + 0.34 * arch);
                let mut yb = -ht * (0.74 + 0.26 * arch);
                // Thenar (radial, near the wrist) and hypothenar pads on the palmar side.
                let thenar = [0.0, 0.003, 0.005, 0.003, 0.0, 0.0][s] * (c.saturating_sub(4) as f64 / 4.0);
                let hypo =
                    [0.0, 0.001, 0.002, 0.002, 0.001, 0.0][s] * ((3usize.saturating_sub(c)) as f64 / 3.0);
                yb -= (thenar + hypo) * pt;
                let d = if d.is_nan() { dm - 0.011 * pl } else { d * pl };
                d_top = d;
                d_bot = d;
                z = zz;
                y_top = yt;
                y_bot = yb;
            } else {
                let (ht, tilt_top, tilt_bot) = if c % 2 == 1 {
                    (0.0125, 0.003, 0.011)
                } else if c == 0 || c == COLS - 1 {
                    (0.0085, -0.006, 0.001)
                } else {
                    // Webs between fingers: U-shaped, a third of the way up the proximal phalanx
                    // on the palmar side.
                    (0.0090, 0.009, 0.017)
                };
                let ym = 0.5 * (mcp[k_lo][2] + mcp[k_hi][2]);
                d_top = dm + tilt_top * pl;
                d_bot = dm + tilt_bot * pl;
                z = knuckle_z[c];
                y_top = ym + ht * pt * p.finger_thickness.sqrt();
                y_bot = ym - ht * pt * p.finger_thickness.sqrt();
            }
            let mut m = column_membership(c);
            // The thumb's port (radial side, stations 1..3) moves partly with the thumb.
            if c == COLS - 1 && (1..=3).contains(&s) {
                let t = if s == 2 { 0.7 } else { 0.5 };
                m = [0.0, 0.0, 0.0, 1.0 - t, t];
            }
            top[s][c] = b.push(mano(d_top, z, y_top), m);
            bottom[s][c] = b.push(mano(d_bot, z, y_bot), m);
        }
    }
    // Palm faces (CCW from outside; see the orientation notes in the module docs).
    for s in 0..STATIONS - 1 {
        for c in 0..COLS - 1 {
            b.faces
                .push(vec![top[s][c], top[s + 1][c], top[s + 1][c + 1], top[s][c + 1]]);
            b.faces.push(vec![
                bottom[s][c],
                bottom[s][c + 1],
                bottom[s + 1][c + 1],
                bottom[s + 1][c],
            ]);
        }
        b.faces
            .push(vec![top[s][0], bottom[s][0], bottom[s + 1][0], top[s + 1][0]]);
        if !(1..3).contains(&s) {
            let r = COLS - 1;
            b.faces
                .push(vec![top[s][r], top[s + 1][r], bottom[s + 1][r], bottom[s][r]]);
        }
    }
    for c in 0..COLS - 1 {
        b.faces
            .push(vec![top[0][c], top[0][c + 1], bottom[0][c + 1], bottom[0][c]]);
    }
    let last = STATIONS - 1;
    let mut ports = [0usize; 4];
    for (k, port) in ports.iter_mut().enumerate() {
        let c = 2 * k;
        b.faces.push(vec![
            top[last][c],
            bottom[last][c],
            bottom[last][c + 1],
            bottom[last][c + 2],
            top[last][c + 2],
            top[last][c + 1],
        ]);
        *port = b.faces.len() - 1;
    }
    let r = COLS - 1;
    b.faces.push(vec![
        top[1][r],
        top[2][r],
        top[3][r],
        bottom[3][r],
        bottom[2][r],
        bottom[1][r],
    ]);
    let thumb_port = b.faces.len() - 1;

    // Joints and the long fingers.
    let mut joints = [[0.0; 3]; 16];
    let mut bone_dirs = [[0.0; 3]; 16];
    bone_dirs[0] = [-1.0, 0.0, 0.0];
    let up = [0.0, 1.0, 0.0];
    let joint_ids = super::params::FINGER_JOINTS;
    let mut cap_faces = [0usize; 5];
    for k in 0..4 {
        let t = [-fan[k].cos(), 0.0, fan[k].sin()];
        let base = mano(mcp[k][0], mcp[k][1], mcp[k][2]);
        let [l1, l2, l3] = lengths[k];
        let r = FINGERS[k].radius * p.finger_thickness;
        let pip = add(base, scale(t, l1));
        let dip = add(pip, scale(t, l2));
        for (n, j) in joint_ids[k].iter().enumerate() {
            joints[*j] = [base, pip, dip][n];
            bone_dirs[*j] = t;
        }
        // (distance from MCP, half-width, half-height) of each ring.
        let rings = [
            (0.26 * l1, 1.14 * r, 1.02 * r),
            (0.50 * l1, 1.08 * r, 0.96 * r),
            (0.72 * l1, 1.00 * r, 0.90 * r),
            (l1, 1.04 * r, 0.90 * r),
            (l1 + 0.5 * l2, 0.93 * r, 0.83 * r),
            (l1 + l2, 0.92 * r, 0.80 * r),
            (l1 + l2 + 0.48 * l3, 0.88 * r, 0.76 * r),
            (l1 + l2 + 0.98 * l3, 0.56 * r, 0.46 * r),
        ];
        let sections: Vec<Section> = rings
            .iter()
            .enumerate()
            .map(|(i, &(dist, hw, hh))| Section {
                centre: add(base, scale(t, dist)),
                axis: t,
                up,
                half_width: hw,
                half_height: hh,
                tilt: if i == 0 { 0.008 } else { 0.0 },
            })
            .collect();
        b.extrude(ports[k], &sections, k);
        cap_faces[k] = ports[k];
    }

    // The thumb: CMC inside the thenar, rest direction ~50° toward +z and a little palmar.
    let tl = p.thumb_length;
    let cmc = mano(0.022 * pl, 0.026 * pw, -0.008 * pt);
    let dirs = [
        normalize_or_zero(mano(0.62, 0.74, -0.26)),
        normalize_or_zero(mano(0.75, 0.62, -0.20)),
        normalize_or_zero(mano(0.82, 0.54, -0.16)),
    ];
    let (lm, lp, lt) = (0.046 * tl, 0.032 * tl, 0.028 * tl);
    let tmcp = add(cmc, scale(dirs[0], lm));
    let tip_joint = add(tmcp, scale(dirs[1], lp));
    joints[13] = cmc;
    joints[14] = tmcp;
    joints[15] = tip_joint;
    bone_dirs[13] = dirs[0];
    bone_dirs[14] = dirs[1];
    bone_dirs[15] = dirs[2];
    let nail = mano(0.0, 0.65, 0.76);
    let rt = p.finger_thickness;
    let bis = |a: [f64; 3], c: [f64; 3]| normalize_or_zero(add(a, c));
    let thumb_rings = [
        (add(cmc, scale(dirs[0], 0.45 * lm)), dirs[0], 0.0190, 0.0150),
        (add(cmc, scale(dirs[0], 0.78 * lm)), dirs[0], 0.0135, 0.0120),
        (tmcp, bis(dirs[0], dirs[1]), 0.0112, 0.0100),
        (add(tmcp, scale(dirs[1], 0.5 * lp)), dirs[1], 0.0102, 0.0092),
        (tip_joint, bis(dirs[1], dirs[2]), 0.0102, 0.0090),
        (add(tip_joint, scale(dirs[2], 0.48 * lt)), dirs[2], 0.0098, 0.0084),
        (add(tip_joint, scale(dirs[2], 0.98 * lt)), dirs[2], 0.0060, 0.0050),
    ];
    let sections: Vec<Section> = thumb_rings
        .iter()
        .map(|&(centre, axis, hw, hh)| Section {
            centre,
            axis,
            up: nail,
            half_width: hw * rt,
            half_height: hh * rt,
            tilt: 0.0,
        })
        .collect();
    b.extrude(thumb_port, &sections, THUMB);
    cap_faces[THUMB] = thumb_port;

    // Overall size about the wrist joint (the origin).
    let verts = b.verts.iter().map(|&v| scale(v, p.scale)).collect();
    let joints = joints.map(|j| scale(j, p.scale));
    Cage {
        verts,
        faces: b.faces,
        membership: b.membership,
        cap_faces,
        joints,
        bone_dirs,
    }
}
