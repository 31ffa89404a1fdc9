//! Uncertainty of a fitted hand (paper §5): which of its 20 segments are unobserved or
//! error-prone, and what that means for the 23 anatomical parameters and the 21 keypoints.
//!
//! The math, usable without the runtime (the `uncertainty` node calls it per hand and frame):
//!
//! - **unobserved**: `|V_vis^i| / |S3d^i| < τ_v`, where `V_vis^i` are the *distinct* vertices of
//!   segment i (by the model's vertex labels, i.e. S3d membership) that appear in some pair of C3d
//!   and that the camera can see (no observed depth in front of them, [`occluded_vertices`]; an
//!   addition to the paper, off with `occlusion_margin = 0`).
//! - **error-prone 3D**: among the matched vertices of segment i, the fraction whose mean depth error
//!   `E_z(v)` (mean over all pairs of C3d that include v of `|z_point − z_vertex|`, the vertex taken
//!   from the *fitted* mesh) exceeds ε_3d is `> τ_3d`. The paper writes `|P3d| / |S3d|` (over all
//!   segment vertices); DESIGN.md and the reference code use the matched vertices as denominator,
//!   which is what we do: with the paper's denominator a half-visible segment could never reach 0.5.
//! - **error-prone 2D**: among the segment's pixels S2d^i (pixels whose *predicted* label d(F) is
//!   i), the fraction where the fitted model is rendered (C2d ∩ M_v) and the L1 correspondence error
//!   `Σ_c |F(x,y)_c − F_v(x,y)_c|` exceeds ε_2d is `≥ τ_2d` (DESIGN.md's "reaches"; the paper
//!   writes `>`). Pixels outside the rendered silhouette count in the denominator only, as in the
//!   paper's definition of P2d ⊂ C2d.
//!
//! Units of ε_2d: F lives in [0, 1]^3 here. The reference implementation compares 8-bit colours
//! (0–255 per channel), where its default "2" is a tiny error; [`Eps2dUnits`] lets a graph give the
//! threshold in either unit. Our default (0.1 in [0, 1] units, 25.5 in 8-bit units) sits between
//! the L1 error of realistic prediction noise (σ = 0.02 per channel gives a mean L1 of 0.05) and
//! that of a pixel given a neighbouring finger's code (finger hues are 0.11–0.28 apart on the
//! built-in hand; saturation bins about 0.15).

pub mod eval;

use sharpy_geometry::depth::METRES_PER_MM;
use sharpy_geometry::{GeometryError, Image, Intrinsics, Rasterizer};
use sharpy_hand::segments::{FINGER_JOINTS, NUM_FINGERS, NUM_LABELS, label, label_params};
use sharpy_hand::skinning::TIP_TO_KEYPOINT;
use sharpy_hand::{CorrespondenceSpace, HandModel, NUM_ANATOMICAL, NUM_KEYPOINTS};
use sharpy_messages::{BBox, HandMatches, HandUncertainty, SegmentUncertainty, Side};
use thiserror::Error;

/// How ε_2d is expressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Eps2dUnits {
    /// L1 error of correspondence values in [0, 1]^3 (summed over 3 channels, at most 3).
    Unit,
    /// L1 error of 8-bit colours (0–255 per channel, summed, at most 765), the reference code's
    /// convention: the threshold is divided by 255.
    Byte,
}

sharpy_core::choice_names!(Eps2dUnits {
    Unit => "unit",
    Byte => "byte",
});

/// Thresholds of the uncertainty test (paper §5; defaults from DESIGN.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UncertaintyConfig {
    /// τ_v: a segment with fewer matched vertices than this fraction of its vertices is unobserved.
    pub tau_v: f64,
    /// ε_2d: L1 correspondence error above which a pixel is error-prone, in `eps_2d_units`.
    pub eps_2d: f64,
    /// Unit of `eps_2d`.
    pub eps_2d_units: Eps2dUnits,
    /// τ_2d: a segment is error-prone (2D) when at least this fraction of its pixels are.
    pub tau_2d: f64,
    /// ε_3d (m): mean depth error above which a matched vertex is error-prone.
    pub eps_3d: f64,
    /// τ_3d: a segment is error-prone (3D) when more than this fraction of its matched vertices are.
    pub tau_3d: f64,
    /// Occlusion margin (m) of the unobserved test: a matched vertex counts as seen only if the
    /// observed depth at its projection is not nearer than the vertex by more than this (see
    /// [`occluded_vertices`]); 0 = the paper's plain count of matched vertices.
    pub occlusion_margin: f64,
}

impl Default for UncertaintyConfig {
    fn default() -> Self {
        Self {
            tau_v: 0.08,
            eps_2d: 0.1,
            eps_2d_units: Eps2dUnits::Unit,
            tau_2d: 0.4,
            eps_3d: 0.1,
            tau_3d: 0.5,
            occlusion_margin: 0.01,
        }
    }
}

impl UncertaintyConfig {
    /// ε_2d in [0, 1]^3 units.
    pub fn eps_2d_unit(&self) -> f64 {
        match self.eps_2d_units {
            Eps2dUnits::Unit => self.eps_2d,
            Eps2dUnits::Byte => self.eps_2d / 255.0,
        }
    }
}

/// What can go wrong while judging a hand.
#[derive(Debug, Error)]
pub enum UncertaintyError {
    /// The fitted mesh does not have the model's vertex count.
    #[error("the fitted hand has {got} vertices but the model has {expected}")]
    VertexCount {
        /// Vertices of the model.
        expected: usize,
        /// Vertices in the hand state.
        got: usize,
    },
    /// The detection's images do not have the size of its box.
    #[error("detection images are {got_w}×{got_h} but the box is {box_w}×{box_h}")]
    CropSize {
        /// Image width.
        got_w: u32,
        /// Image height.
        got_h: u32,
        /// Box width.
        box_w: u32,
        /// Box height.
        box_h: u32,
    },
    /// Rendering the fitted hand failed.
    #[error("rendering the fitted hand: {0}")]
    Render(#[from] GeometryError),
    /// The model's correspondence space could not be built.
    #[error(transparent)]
    Space(#[from] sharpy_hand::correspondence::CorrespondenceError),
}

/// The per-model tables the test needs: vertex labels (S3d), segment sizes, c(v) and the faces.
#[derive(Clone, Debug)]
pub struct SegmentModel {
    /// d(c(v)) per vertex.
    pub vertex_labels: Vec<u8>,
    /// |S3d^i| per label.
    pub segment_sizes: [usize; NUM_LABELS],
    /// c(v) per vertex, to render F_v.
    pub colors: Vec<[f32; 3]>,
    /// Triangles of the mesh.
    pub faces: Vec<[u32; 3]>,
}

impl SegmentModel {
    /// The tables of a model (builds its correspondence space once).
    pub fn new(model: &HandModel) -> Result<Self, UncertaintyError> {
        let space = CorrespondenceSpace::new(model)?;
        let mut segment_sizes = [0; NUM_LABELS];
        for (l, size) in segment_sizes.iter_mut().enumerate() {
            *size = space.vertices_of(l as u8).len();
        }
        Ok(Self {
            vertex_labels: space.vertex_labels().to_vec(),
            segment_sizes,
            colors: space.colors().to_vec(),
            faces: model.faces.clone(),
        })
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertex_labels.len()
    }
}

/// Per segment: the matched fraction `|V_vis| / |S3d|` and the error-prone fraction of the matched
/// vertices (E_z(v) > ε_3d), from the pairs of C3d and the fitted mesh (camera frame). Vertices
/// marked in `occluded` (see [`occluded_vertices`]) do not count in V_vis; the 3D test still
/// judges every matched vertex, as the paper does.
pub fn ratios_3d(
    model: &SegmentModel,
    matches: &HandMatches,
    fitted: &[[f32; 3]],
    eps_3d: f64,
    occluded: Option<&[bool]>,
) -> Result<([f32; NUM_LABELS], [f32; NUM_LABELS]), UncertaintyError> {
    let nv = model.num_vertices();
    if fitted.len() != nv {
        return Err(UncertaintyError::VertexCount {
            expected: nv,
            got: fitted.len(),
        });
    }
    // Sum of |Δz| and pair count per vertex: E_z(v) is their ratio.
    let mut sum = vec![0.0f64; nv];
    let mut count = vec![0u32; nv];
    for m in &matches.c3d {
        let v = m.vertex as usize;
        if let (Some(s), Some(c), Some(p)) = (sum.get_mut(v), count.get_mut(v), fitted.get(v)) {
            *s += (m.point[2] as f64 - p[2] as f64).abs();
            *c += 1;
        }
    }
    let mut seen = [0usize; NUM_LABELS];
    let mut matched = [0usize; NUM_LABELS];
    let mut wrong = [0usize; NUM_LABELS];
    for v in 0..nv {
        let l = model.vertex_labels[v] as usize;
        if l >= NUM_LABELS || count[v] == 0 {
            continue;
        }
        matched[l] += 1;
        if !occluded.and_then(|o| o.get(v)).copied().unwrap_or(false) {
            seen[l] += 1;
        }
        if sum[v] / count[v] as f64 > eps_3d {
            wrong[l] += 1;
        }
    }
    let visible = std::array::from_fn(|l| ratio(seen[l], model.segment_sizes[l]));
    let error = std::array::from_fn(|l| ratio(wrong[l], matched[l]));
    Ok((visible, error))
}

/// Per vertex of the fitted mesh: whether something observed lies in front of it, i.e. the depth
/// image (millimetres, 0 = no reading) at its projection is nearer than the vertex by more than
/// `margin` (m). Pixels without a reading, and vertices outside the image, count as not occluded.
///
/// Why: a pixel's correspondence picks the nearest vertex in F-space, and where a finger vanishes
/// behind an occluder the visible sliver's nearest vertices lie partly *behind* the occluder's
/// edge. Counted as matched they inflate |V_vis| by the ring of vertices along the occlusion
/// boundary, which on a mostly hidden segment is most of its count (measured on `ball_rotation`:
/// segments truly 4–8 % visible read 8–13 %). The ground truth's visible fraction is the fraction
/// of vertices the camera sees; this test asks the same of the fitted mesh and the observed depth.
pub fn occluded_vertices(
    fitted: &[[f32; 3]],
    depth: &Image<u16>,
    intrinsics: &Intrinsics,
    margin: f64,
) -> Vec<bool> {
    fitted
        .iter()
        .map(|v| {
            let p = v.map(f64::from);
            let Some((px, py)) = intrinsics.project(p).and_then(|uv| intrinsics.pixel_of(uv)) else {
                return false;
            };
            match depth.get(px, py) {
                Some(&mm) if mm > 0 => f64::from(mm) * METRES_PER_MM < p[2] - margin,
                _ => false,
            }
        })
        .collect()
}

/// The correspondence image F_v of the fitted mesh over a detection box: c(v) interpolated where
/// the mesh is visible, NaN elsewhere (outside M_v).
pub fn render_correspondence(
    raster: &mut Rasterizer,
    model: &SegmentModel,
    fitted: &[[f32; 3]],
    intrinsics: &Intrinsics,
    bbox: &BBox,
) -> Result<Image<[f32; 3]>, UncertaintyError> {
    if fitted.len() != model.num_vertices() {
        return Err(UncertaintyError::VertexCount {
            expected: model.num_vertices(),
            got: fitted.len(),
        });
    }
    // Render only the box: the same camera with the principal point moved to the crop.
    let crop = Intrinsics {
        cx: intrinsics.cx - bbox.x0 as f64,
        cy: intrinsics.cy - bbox.y0 as f64,
        width: bbox.width().max(1),
        height: bbox.height().max(1),
        ..*intrinsics
    };
    let vis = raster.render(fitted, &model.faces, &crop)?;
    Ok(vis.interpolate(&model.colors, [f32::NAN; 3])?)
}

/// Per segment: the fraction of its pixels S2d (by predicted label) that lie inside the rendered
/// silhouette with an L1 error `Σ|F − F_v| > eps` (in [0, 1]^3 units).
pub fn ratios_2d(
    labels: &Image<u8>,
    predicted: &Image<[f32; 3]>,
    rendered: &Image<[f32; 3]>,
    eps: f64,
) -> Result<[f32; NUM_LABELS], UncertaintyError> {
    for img in [predicted.size(), rendered.size()] {
        if img != labels.size() {
            return Err(UncertaintyError::CropSize {
                got_w: img.0,
                got_h: img.1,
                box_w: labels.width(),
                box_h: labels.height(),
            });
        }
    }
    let mut total = [0usize; NUM_LABELS];
    let mut wrong = [0usize; NUM_LABELS];
    let pixels = labels.data().iter().zip(predicted.data()).zip(rendered.data());
    for ((&l, f), fv) in pixels {
        let l = l as usize;
        if l >= NUM_LABELS {
            continue;
        }
        total[l] += 1;
        if fv[0].is_nan() {
            continue;
        }
        if l1_error(f, fv) > eps {
            wrong[l] += 1;
        }
    }
    Ok(std::array::from_fn(|l| ratio(wrong[l], total[l])))
}

/// The 2D test's error of a pixel: the L1 distance Σ_c |F_c − F_v,c| of two correspondence values.
pub fn l1_error(f: &[f32; 3], g: &[f32; 3]) -> f64 {
    (0..3).map(|c| (f[c] as f64 - g[c] as f64).abs()).sum()
}

/// The fraction `num / den` as the tests compare it (0 for an empty denominator).
pub fn ratio(num: usize, den: usize) -> f32 {
    if den == 0 {
        0.0
    } else {
        (num as f64 / den as f64) as f32
    }
}

/// The verdict on each segment from its three ratios.
pub fn classify(
    cfg: &UncertaintyConfig,
    visible: &[f32; NUM_LABELS],
    error_2d: &[f32; NUM_LABELS],
    error_3d: &[f32; NUM_LABELS],
) -> [SegmentUncertainty; NUM_LABELS] {
    std::array::from_fn(|l| SegmentUncertainty {
        unobserved: (visible[l] as f64) < cfg.tau_v,
        error_2d: is_error_2d(error_2d[l], cfg.tau_2d),
        error_3d: error_3d[l] as f64 > cfg.tau_3d,
        visible_ratio: visible[l],
        error_2d_ratio: error_2d[l],
        error_3d_ratio: error_3d[l],
    })
}

/// The 2D test on a segment's fraction of error-prone pixels: error-prone when it reaches τ_2d.
pub fn is_error_2d(fraction: f32, tau_2d: f64) -> bool {
    fraction as f64 >= tau_2d
}

/// Judges one fitted hand against its correspondences: ratios, flags and the mapped verdicts.
/// `rendered` is F_v over the detection box (see [`render_correspondence`]); `None` skips the 2D
/// test (all 2D ratios 0). `observed` is the frame's depth image (mm) and camera: with it and
/// `cfg.occlusion_margin > 0`, matched vertices hidden behind observed depth do not count as seen
/// ([`occluded_vertices`]); `None` counts every matched vertex as seen.
pub fn judge_hand(
    cfg: &UncertaintyConfig,
    model: &SegmentModel,
    side: Side,
    matches: &HandMatches,
    fitted: &[[f32; 3]],
    rendered: Option<&Image<[f32; 3]>>,
    observed: Option<(&Image<u16>, &Intrinsics)>,
) -> Result<HandUncertainty, UncertaintyError> {
    let occluded = observed
        .filter(|_| cfg.occlusion_margin > 0.0)
        .map(|(depth, k)| occluded_vertices(fitted, depth, k, cfg.occlusion_margin));
    let (visible, error_3d) = ratios_3d(model, matches, fitted, cfg.eps_3d, occluded.as_deref())?;
    let error_2d = match rendered {
        Some(fv) => {
            let det = &matches.labelled.detection;
            ratios_2d(
                &matches.labelled.labels,
                &det.correspondence,
                fv,
                cfg.eps_2d_unit(),
            )?
        }
        None => [0.0; NUM_LABELS],
    };
    let segments = classify(cfg, &visible, &error_2d, &error_3d);
    Ok(hand_uncertainty(side, segments))
}

/// Wraps per-segment verdicts with their parameter and keypoint maps.
pub fn hand_uncertainty(side: Side, segments: [SegmentUncertainty; NUM_LABELS]) -> HandUncertainty {
    let flags = segments.map(|s| s.uncertain());
    HandUncertainty {
        side,
        uncertain_params: params_of(&flags),
        uncertain_keypoints: keypoints_of(&flags),
        segments,
        wrong_observations: None,
    }
}

/// A fully unobserved hand (no correspondences at all): every segment flagged.
pub fn unobserved_hand(side: Side) -> HandUncertainty {
    let seg = SegmentUncertainty {
        unobserved: true,
        ..SegmentUncertainty::default()
    };
    hand_uncertainty(side, [seg; NUM_LABELS])
}

/// Segment → anatomical parameters (paper §5): each finger segment flags the parameters of the
/// joint that moves it (`label_params`). Palm regions move with the global R, t only, which are
/// not among the 23; see [`global_uncertain`].
pub fn params_of(uncertain: &[bool]) -> [bool; NUM_ANATOMICAL] {
    let mut out = [false; NUM_ANATOMICAL];
    for (l, _) in uncertain.iter().enumerate().filter(|(_, u)| **u) {
        for &p in label_params(l as u8) {
            if let Some(o) = out.get_mut(p) {
                *o = true;
            }
        }
    }
    out
}

/// Keypoints (manopth order) placed by each finger segment, base to tip: the keypoint at the
/// distal end of segments 1, 2, 3 of finger f (the joint after it, or the fingertip).
pub fn finger_keypoints(finger: usize) -> [usize; 4] {
    use sharpy_hand::segments::joint_keypoint;
    let j = FINGER_JOINTS[finger];
    let kp = |joint: usize| joint_keypoint(joint).unwrap_or(0);
    [kp(j[0]), kp(j[1]), kp(j[2]), TIP_TO_KEYPOINT[finger]]
}

/// Segment → keypoints. A keypoint is uncertain when any segment of the kinematic chain that places
/// it is: the finger's base keypoint (MCP, thumb CMC) follows its palm region; the keypoint at the
/// distal end of segment s follows segments 1..=s of its finger and its palm region (an unknown
/// proximal rotation moves everything distal to it). The wrist follows the global pose
/// ([`global_uncertain`]).
pub fn keypoints_of(uncertain: &[bool]) -> [bool; NUM_KEYPOINTS] {
    let u = |l: u8| uncertain.get(l as usize).copied().unwrap_or(false);
    let mut out = [false; NUM_KEYPOINTS];
    out[0] = global_uncertain(uncertain);
    for f in 0..NUM_FINGERS {
        let kps = finger_keypoints(f);
        let mut chain = u(label(f, 0));
        out[kps[0]] = chain;
        for s in 1..=3 {
            chain |= u(label(f, s));
            out[kps[s]] = chain;
        }
    }
    out
}

/// Whether the global pose (R, t, wrist keypoint) is uncertain: a majority (≥ 3) of the 5 palm
/// regions is flagged. One hidden palm region leaves the wrist well constrained by the others.
pub fn global_uncertain(uncertain: &[bool]) -> bool {
    (0..NUM_FINGERS)
        .filter(|&f| uncertain.get(label(f, 0) as usize).copied().unwrap_or(false))
        .count()
        >= 3
}

/// The keypoint whose position a segment's own joint determines: the distal end of a finger
/// segment, the base keypoint of the finger for a palm region. Used to judge a segment by its
/// ground-truth keypoint error.
pub fn segment_keypoint(seg: u8) -> usize {
    let (f, s) = (seg as usize / 4, seg as usize % 4);
    if f >= NUM_FINGERS {
        return 0;
    }
    finger_keypoints(f)[s]
}
