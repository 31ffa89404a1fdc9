//! The correspondence space c(v) ∈ [0,1]³ (paper §3, an HSV cylinder around the flat rest pose) and
//! its discretisation d(): [0,1]³ → 20 segment labels, with bins derived from the model's joints.
//!
//! Construction (rest pose, β = 0): the cylinder axis is the thinnest bounding-box axis (y for MANO);
//! "forward" f is the wrist → finger-MCP direction in the plane across that axis, "lateral" l points
//! to the thumb side. Hue = angle of (p − C) from f, C = wrist − 10 cm·f, signed so that the thumb
//! is smallest, rescaled over all vertices to [0,1]. Saturation = ‖p − O‖ / L_f, O = wrist − 3 cm·f,
//! L_f the length of the finger axis O → tip nearest to p (all planar), clamped to [0,1].
//! Value = 0.35·n_y + 0.65 (n the rest-pose normal, y the thin axis).
//!
//! d(): the finger is the hue bin, the segment the saturation bin of that finger. The bins come from
//! the model itself, in two steps: (1) from its joints — hue boundaries halfway between neighbouring
//! fingers' hues (the mean hue of each finger's three joints and tip), saturation boundaries at the
//! saturations of each finger's three joints (MCP/PIP/DIP, thumb CMC/MCP/IP); (2) each boundary is
//! then moved, within the interval between its neighbours, to the value that best separates the
//! vertices by their dominant skinning joint (ties: nearest the joint-derived value), because a
//! joint centre is only roughly where the skin switches bones. So d() fits any MANO-format model
//! and its labels follow the joints that move each vertex (what §5 needs: segment → pose parameter).

use crate::model::{HandModel, NUM_JOINTS};
use crate::segments::{FINGER_JOINTS, FINGER_TIP, NUM_FINGERS, NUM_LABELS, label};
use crate::skinning::vertex_normals;
use sharpy_core::vec3::{Vec3, cross, dot, norm, normalize, scale, sub};
use thiserror::Error;

/// Distance of the hue cylinder's centre behind the wrist (metres, paper reference code).
pub const HUE_CENTER_BEHIND: f64 = 0.10;
/// Distance of the saturation origin behind the wrist (metres).
pub const SATURATION_ORIGIN_BEHIND: f64 = 0.03;

/// The model's geometry does not allow a correspondence space.
#[derive(Debug, Error, PartialEq)]
pub enum CorrespondenceError {
    /// A direction (forward, lateral) or a finger axis has zero length, or hue has no extent.
    #[error("correspondence space: degenerate {what}")]
    Degenerate {
        /// What was degenerate.
        what: &'static str,
    },
    /// An index (face, regressor, tip) points outside the mesh.
    #[error("correspondence space: {array} index {index} is outside the mesh of {limit} vertices")]
    BadIndex {
        /// Which array.
        array: &'static str,
        /// The index.
        index: usize,
        /// Vertices in the model.
        limit: usize,
    },
}

/// The correspondence space of one model: per-vertex coordinates, labels, segment vertex sets S3d
/// and the bins of d().
#[derive(Clone, Debug, PartialEq)]
pub struct CorrespondenceSpace {
    colors: Vec<[f32; 3]>,
    labels: Vec<u8>,
    sets: Vec<Vec<u32>>,
    /// Hue boundaries between fingers 0|1, 1|2, 2|3, 3|4 (increasing).
    pub hue_bounds: [f64; NUM_FINGERS - 1],
    /// Per finger: saturation boundaries palm|1, 1|2, 2|3.
    pub sat_bounds: [[f64; 3]; NUM_FINGERS],
    /// Per finger: the mean hue of its joints and tip.
    pub finger_hues: [f64; NUM_FINGERS],
    geo: Geometry,
}

/// The planar frame of the cylinder.
#[derive(Clone, Debug, PartialEq)]
struct Geometry {
    up: usize,
    forward: Vec3,
    lateral: Vec3,
    center: Vec3,
    origin: Vec3,
    /// Planar finger axes O → tip and their lengths.
    axes: [(Vec3, f64); NUM_FINGERS],
    hue_min: f64,
    hue_max: f64,
}

impl Geometry {
    /// Projection onto the plane across the cylinder axis.
    fn planar(&self, p: Vec3) -> Vec3 {
        let mut q = p;
        q[self.up] = 0.0;
        q
    }

    /// Signed angle of p around the centre, from forward, thumb side negative.
    fn angle(&self, p: Vec3) -> f64 {
        let d = sub(self.planar(p), self.center);
        (-dot(d, self.lateral)).atan2(dot(d, self.forward))
    }

    fn hue(&self, p: Vec3) -> f64 {
        ((self.angle(p) - self.hue_min) / (self.hue_max - self.hue_min)).clamp(0.0, 1.0)
    }

    /// Planar distance from O over finger f's axis length, clamped.
    fn saturation_for(&self, p: Vec3, f: usize) -> f64 {
        (norm(sub(self.planar(p), self.origin)) / self.axes[f].1).clamp(0.0, 1.0)
    }

    /// The finger whose axis segment O → tip is nearest to p (planar).
    fn nearest_finger(&self, p: Vec3) -> usize {
        let d = sub(self.planar(p), self.origin);
        let dist = |f: usize| {
            let (a, len) = self.axes[f];
            let t = (dot(d, a) / (len * len)).clamp(0.0, 1.0);
            norm(sub(d, scale(a, t)))
        };
        (0..NUM_FINGERS)
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .unwrap_or(0)
    }
}

impl CorrespondenceSpace {
    /// Builds the space on the model's flat rest pose (β = 0).
    pub fn new(model: &HandModel) -> Result<Self, CorrespondenceError> {
        let n = model.num_vertices();
        let verts = &model.v_template;
        for f in &model.faces {
            if let Some(&i) = f.iter().find(|&&i| i as usize >= n) {
                return Err(bad("f", i as usize, n));
            }
        }
        let mut normals = vec![[0.0; 3]; n];
        vertex_normals(&model.faces, verts, &mut normals);
        let mut joints = [[0.0; 3]; NUM_JOINTS];
        for (j, row) in model.j_regressor.iter().enumerate().take(NUM_JOINTS) {
            for &(v, w) in row {
                let p = verts.get(v as usize).ok_or(bad("J_regressor", v as usize, n))?;
                joints[j] = [
                    joints[j][0] + w * p[0],
                    joints[j][1] + w * p[1],
                    joints[j][2] + w * p[2],
                ];
            }
        }
        let mut tips = [[0.0; 3]; NUM_FINGERS];
        for (f, t) in tips.iter_mut().enumerate() {
            let v = model.tip_vertices[FINGER_TIP[f]] as usize;
            *t = *verts.get(v).ok_or(bad("tip_vertices", v, n))?;
        }
        let geo = geometry(verts, &joints, &tips)?;
        // Hue and saturation of every finger's joints define the bins of d().
        let mut finger_hues = [0.0; NUM_FINGERS];
        let mut sat_bounds = [[0.0; 3]; NUM_FINGERS];
        for f in 0..NUM_FINGERS {
            let chain = FINGER_JOINTS[f].map(|j| joints[j]);
            finger_hues[f] = (chain.iter().map(|&p| geo.hue(p)).sum::<f64>() + geo.hue(tips[f])) / 4.0;
            for (s, p) in chain.iter().enumerate() {
                sat_bounds[f][s] = geo.saturation_for(*p, f);
            }
        }
        let mut hue_bounds = [0.0; NUM_FINGERS - 1];
        for f in 0..NUM_FINGERS - 1 {
            hue_bounds[f] = 0.5 * (finger_hues[f] + finger_hues[f + 1]);
        }
        if finger_hues.windows(2).any(|w| w[0] >= w[1]) {
            return Err(CorrespondenceError::Degenerate {
                what: "finger hue order",
            });
        }
        calibrate(model, &geo, &finger_hues, &mut hue_bounds, &mut sat_bounds);
        let mut space = Self {
            colors: Vec::with_capacity(n),
            labels: Vec::with_capacity(n),
            sets: vec![Vec::new(); NUM_LABELS],
            hue_bounds,
            sat_bounds,
            finger_hues,
            geo,
        };
        for (v, (p, nrm)) in verts.iter().zip(&normals).enumerate() {
            let c = space.coordinate(*p, *nrm);
            let l = space.label_of(c);
            space.colors.push(c);
            space.labels.push(l);
            space.sets[l as usize].push(v as u32);
        }
        Ok(space)
    }

    /// c(p) for a rest-pose point with unit normal n.
    fn coordinate(&self, p: Vec3, n: Vec3) -> [f32; 3] {
        let g = &self.geo;
        let hue = g.hue(p);
        let sat = g.saturation_for(p, g.nearest_finger(p));
        let value = (0.35 * n[g.up] + 0.65).clamp(0.0, 1.0);
        [hue as f32, sat as f32, value as f32]
    }

    /// c(v) per vertex (hue, saturation, value).
    pub fn colors(&self) -> &[[f32; 3]] {
        &self.colors
    }

    /// d(c(v)) per vertex.
    pub fn vertex_labels(&self) -> &[u8] {
        &self.labels
    }

    /// d(): the segment label (0..20) of a correspondence coordinate. Out-of-range and NaN
    /// components are clamped into the nearest bin.
    pub fn label_of(&self, c: [f32; 3]) -> u8 {
        let (h, s) = (c[0] as f64, c[1] as f64);
        let finger = self.hue_bounds.iter().filter(|&&b| h >= b).count();
        let segment = self.sat_bounds[finger].iter().filter(|&&b| s >= b).count();
        label(finger, segment)
    }

    /// The vertex set S3d of a label (empty for labels ≥ 20).
    pub fn vertices_of(&self, label: u8) -> &[u32] {
        self.sets.get(label as usize).map_or(&[], |s| s.as_slice())
    }

    /// Index of the cylinder axis (the thinnest bounding-box axis: 1 = y for MANO).
    pub fn cylinder_axis(&self) -> usize {
        self.geo.up
    }
}

fn bad(array: &'static str, index: usize, limit: usize) -> CorrespondenceError {
    CorrespondenceError::BadIndex { array, index, limit }
}

/// The cylinder frame from the rest mesh, joints and tips.
fn geometry(
    verts: &[Vec3],
    joints: &[Vec3; NUM_JOINTS],
    tips: &[Vec3; NUM_FINGERS],
) -> Result<Geometry, CorrespondenceError> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in verts {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let up = (0..3)
        .min_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(1);
    let flat = |mut p: Vec3| {
        p[up] = 0.0;
        p
    };
    let wrist = flat(joints[0]);
    let mcp_mean = scale(
        [1, 4, 7, 10].iter().fold([0.0; 3], |s, &j| {
            [s[0] + joints[j][0], s[1] + joints[j][1], s[2] + joints[j][2]]
        }),
        0.25,
    );
    let degenerate = |what| CorrespondenceError::Degenerate { what };
    let forward = normalize(sub(flat(mcp_mean), wrist)).ok_or(degenerate("forward direction"))?;
    let mut axis = [0.0; 3];
    axis[up] = 1.0;
    // Lateral: in-plane, ⊥ forward, pointing to the index side (index MCP − pinky MCP).
    let side = cross(axis, forward);
    let toward_index = sub(joints[1], joints[7]);
    let lateral = if dot(side, toward_index) >= 0.0 {
        side
    } else {
        scale(side, -1.0)
    };
    let center = sub(wrist, scale(forward, HUE_CENTER_BEHIND));
    let origin = sub(wrist, scale(forward, SATURATION_ORIGIN_BEHIND));
    let mut axes = [([0.0; 3], 0.0); NUM_FINGERS];
    for (f, t) in tips.iter().enumerate() {
        let a = sub(flat(*t), origin);
        let len = norm(a);
        if len < 1e-6 {
            return Err(degenerate("finger axis"));
        }
        axes[f] = (a, len);
    }
    let mut geo = Geometry {
        up,
        forward,
        lateral,
        center,
        origin,
        axes,
        hue_min: 0.0,
        hue_max: 1.0,
    };
    let (mut a_min, mut a_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in verts {
        let a = geo.angle(*p);
        a_min = a_min.min(a);
        a_max = a_max.max(a);
    }
    let extent = a_max - a_min;
    if extent.is_nan() || extent <= 1e-9 {
        return Err(degenerate("hue extent"));
    }
    geo.hue_min = a_min;
    geo.hue_max = a_max;
    Ok(geo)
}

/// The finger (0..5, label order) and segment (1..3) of a joint; `None` for the wrist.
fn joint_finger_segment(joint: usize) -> Option<(usize, usize)> {
    FINGER_JOINTS
        .iter()
        .enumerate()
        .find_map(|(f, js)| js.iter().position(|&j| j == joint).map(|s| (f, s + 1)))
}

/// A vertex for calibration: hue, rest position, dominant joint's (finger, segment).
type Sample = (f64, Vec3, Option<(usize, usize)>);

/// Step (2) of the bins: moves each boundary to best separate vertices by dominant joint.
fn calibrate(
    model: &HandModel,
    geo: &Geometry,
    finger_hues: &[f64; NUM_FINGERS],
    hue_bounds: &mut [f64; NUM_FINGERS - 1],
    sat_bounds: &mut [[f64; 3]; NUM_FINGERS],
) {
    // Per vertex: hue, dominant joint's (finger, segment) or None for the wrist.
    let samples: Vec<Sample> = model
        .v_template
        .iter()
        .zip(&model.weights)
        .map(|(p, w)| {
            let k = (0..NUM_JOINTS)
                .max_by(|&a, &b| w[a].total_cmp(&w[b]))
                .unwrap_or(0);
            (geo.hue(*p), *p, joint_finger_segment(k))
        })
        .collect();
    for f in 0..NUM_FINGERS - 1 {
        let lo = if f == 0 {
            finger_hues[0]
        } else {
            hue_bounds[f - 1].max(finger_hues[f])
        };
        let below: Vec<f64> = samples
            .iter()
            .filter(|s| s.2.map(|x| x.0) == Some(f))
            .map(|s| s.0)
            .collect();
        let above: Vec<f64> = samples
            .iter()
            .filter(|s| s.2.map(|x| x.0) == Some(f + 1))
            .map(|s| s.0)
            .collect();
        hue_bounds[f] = best_threshold(&below, &above, lo, finger_hues[f + 1], hue_bounds[f]);
    }
    for (f, bounds) in sat_bounds.iter_mut().enumerate() {
        let in_bin = |h: f64| hue_bounds.iter().filter(|&&b| h >= b).count() == f;
        // (saturation, expected segment) of this finger's vertices and of the wrist's in its bin.
        let sat: Vec<(f64, usize)> = samples
            .iter()
            .filter(|s| in_bin(s.0))
            .filter_map(|s| match s.2 {
                None => Some((0, s.1)),
                Some((g, seg)) if g == f => Some((seg, s.1)),
                _ => None,
            })
            .map(|(seg, p)| (geo.saturation_for(p, geo.nearest_finger(p)), seg))
            .collect();
        for b in 0..3 {
            let lo = if b == 0 { 0.0 } else { bounds[b - 1] };
            let hi = if b == 2 { 1.0 } else { bounds[b + 1].max(lo) };
            let below: Vec<f64> = sat.iter().filter(|x| x.1 <= b).map(|x| x.0).collect();
            let above: Vec<f64> = sat.iter().filter(|x| x.1 > b).map(|x| x.0).collect();
            bounds[b] = best_threshold(&below, &above, lo, hi, bounds[b].clamp(lo, hi));
        }
    }
}

/// The threshold t in [lo, hi] with the fewest `below` values ≥ t plus `above` values < t;
/// among equally good ones the nearest to `init`. Candidates lie midway between sorted values.
fn best_threshold(below: &[f64], above: &[f64], lo: f64, hi: f64, init: f64) -> f64 {
    let mut all: Vec<(f64, bool)> = below
        .iter()
        .map(|&x| (x, false))
        .chain(above.iter().map(|&x| (x, true)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // errors(t) for t just above all[i−1]: below values ≥ t + above values < t.
    let mut errors = below.len();
    let mut best = (usize::MAX, f64::INFINITY, init);
    let consider = |t: f64, e: usize, best: &mut (usize, f64, f64)| {
        if t >= lo && t <= hi {
            let d = (t - init).abs();
            if e < best.0 || (e == best.0 && d < best.1) {
                *best = (e, d, t);
            }
        }
    };
    let t0 = all.first().map_or(init, |x| x.0 - 1e-9);
    consider(t0.max(lo), errors_at(&all, t0.max(lo)), &mut best);
    for i in 0..all.len() {
        if all[i].1 {
            errors += 1;
        } else {
            errors -= 1;
        }
        let next = all.get(i + 1).map_or(all[i].0 + 1e-9, |x| x.0);
        if next > all[i].0 {
            consider(0.5 * (all[i].0 + next), errors, &mut best);
        }
    }
    // The joint-derived value itself, if as good as the best.
    consider(init, errors_at(&all, init), &mut best);
    if best.0 == usize::MAX {
        init.clamp(lo, hi)
    } else {
        best.2
    }
}

/// Misclassified samples for threshold t.
fn errors_at(all: &[(f64, bool)], t: f64) -> usize {
    all.iter().filter(|(x, above)| (*x >= t) != *above).count()
}
