//! Segment-constrained correspondence matching (paper §3.2): each labelled pixel is paired with the
//! model vertex nearest in correspondence space among the vertices of its own segment, then
//! back-projected from depth and filtered (t_d, t_n) — the `match` stage, feeding C3d/C2d to the fit.
//!
//! The vertex side is fixed: c(v) of the flat rest model, one k-d tree per label (or one over all
//! vertices for the unconstrained baseline of the ablation). The t_3d filter needs the current model
//! and is the fit's job.

use kiddo::SquaredEuclidean;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use sharpy_geometry::depth::METRES_PER_MM;
use sharpy_geometry::{Image, Intrinsics};
use sharpy_hand::CorrespondenceSpace;
use sharpy_messages::{HandMatches, LabelledHand, Match2d, Match3d, MatchFilters, NUM_LABELS};
use thiserror::Error;

/// Reference default of t_d: pixels farther than this from the hand's median depth are dropped (m).
pub const DEFAULT_T_DEPTH: f32 = 0.15;
/// Reference default of t_n: pixels whose depth normal has |n_z| below this are dropped.
pub const DEFAULT_T_NORMAL: f32 = 0.1;

/// A k-d tree over 3-vectors (correspondence colours here, posed vertices in
/// [`crate::closest`]); items index the slice it was built from. Buckets of 16 (the matching
/// bench, every pixel: 2.15 ms against 2.46 with 32 and 2.40 with 8).
pub(crate) type Tree = ImmutableKdTree<f32, u32, 3, 16>;

/// Where the nearest vertex of a pixel is searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MatchMode {
    /// Only among the vertices whose label d(c(v)) equals the pixel's label d(F) (paper §3.2).
    #[default]
    Segment,
    /// Among all vertices: the traditional nearest neighbour (Mueller et al.), the ablation baseline.
    Unconstrained,
}

sharpy_core::choice_names!(MatchMode {
    Segment => "segment",
    Unconstrained => "unconstrained",
});

/// Settings of the matching stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchConfig {
    /// Segment-constrained or unconstrained search.
    pub mode: MatchMode,
    /// t_d (m): drop a pixel whose depth differs from the hand's median depth by more.
    pub t_depth: f32,
    /// t_n: drop a pixel whose unit depth normal has |n_z| below this (grazing or noisy surface).
    pub t_normal: f32,
    /// Drop a match whose distance in correspondence space exceeds this; 0 = no limit.
    pub max_distance: f32,
    /// Grid step of the C3d pixels (1 = every pixel, 2 = every second row and column, …), anchored
    /// at the frame origin so the subset does not move with the box.
    pub stride: u32,
    /// Cap on the C3d candidates: the stride grows until the hand's grid pixels fit; 0 = no cap.
    pub max_points: usize,
    /// Grid step of the C2d pixels.
    pub c2d_stride: u32,
}

impl Default for MatchConfig {
    fn default() -> Self {
        MatchConfig {
            mode: MatchMode::Segment,
            t_depth: DEFAULT_T_DEPTH,
            t_normal: DEFAULT_T_NORMAL,
            max_distance: 0.0,
            stride: 2,
            max_points: 3000,
            c2d_stride: 2,
        }
    }
}

impl MatchConfig {
    /// The filters t_d, t_n and `max_distance`, as the matches carry them.
    pub fn filters(&self) -> MatchFilters {
        MatchFilters {
            t_depth: self.t_depth,
            t_normal: self.t_normal,
            max_distance: self.max_distance,
        }
    }
}

/// What happened to the candidate pixels of one hand.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MatchStats {
    /// Labelled pixels of the hand (all, before the grid).
    pub labelled: u32,
    /// Labelled pixels with a depth measurement (the median's sample).
    pub with_depth: u32,
    /// Grid step used (after the `max_points` cap).
    pub stride: u32,
    /// Labelled pixels on the grid.
    pub candidates: u32,
    /// Dropped: no depth.
    pub no_depth: u32,
    /// Dropped by t_d.
    pub depth_gate: u32,
    /// Dropped by t_n.
    pub normal_gate: u32,
    /// Dropped: the label has no vertices.
    pub no_vertex: u32,
    /// Dropped by `max_distance`.
    pub too_far: u32,
    /// Kept: |C3d|.
    pub matched: u32,
}

impl MatchStats {
    /// Adds another hand's counts (the stride keeps the largest).
    pub fn add(&mut self, o: &MatchStats) {
        self.labelled += o.labelled;
        self.with_depth += o.with_depth;
        self.stride = self.stride.max(o.stride);
        self.candidates += o.candidates;
        self.no_depth += o.no_depth;
        self.depth_gate += o.depth_gate;
        self.normal_gate += o.normal_gate;
        self.no_vertex += o.no_vertex;
        self.too_far += o.too_far;
        self.matched += o.matched;
    }
}

/// Why a hand cannot be matched.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MatchError {
    /// The depth image and the intrinsics disagree.
    #[error("depth image is {depth:?} pixels but the intrinsics say {intr:?}")]
    DepthSize {
        /// Depth image size.
        depth: (u32, u32),
        /// Intrinsics size.
        intr: (u32, u32),
    },
    /// The detection's box leaves the frame, or its crops do not match the box.
    #[error("{side} hand: box {bbox:?} with crops of {crop:?} does not fit a {frame:?} frame")]
    BadBox {
        /// Which hand.
        side: &'static str,
        /// Box (x0, y0, x1, y1).
        bbox: (u32, u32, u32, u32),
        /// Label image size.
        crop: (u32, u32),
        /// Frame size.
        frame: (u32, u32),
    },
    /// The model's correspondence space has no vertices.
    #[error("the model has no vertices to match against")]
    EmptyModel,
}

/// Nearest-vertex search in correspondence space, built once per model.
pub struct Matcher {
    mode: MatchMode,
    /// Per label: the tree over c(v) of its vertices and the vertex ids (tree item → vertex).
    segments: Vec<Option<(Tree, Vec<u32>)>>,
    /// One tree over all vertices (item = vertex id).
    all: Tree,
}

impl std::fmt::Debug for Matcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Matcher")
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

impl Matcher {
    /// Builds the trees from a model's correspondence space.
    pub fn new(space: &CorrespondenceSpace, mode: MatchMode) -> Result<Self, MatchError> {
        let colors = space.colors();
        if colors.is_empty() {
            return Err(MatchError::EmptyModel);
        }
        let segments = (0..NUM_LABELS as u8)
            .map(|l| {
                let ids = space.vertices_of(l);
                if ids.is_empty() {
                    return None;
                }
                let pts: Vec<[f32; 3]> = ids
                    .iter()
                    .filter_map(|&v| colors.get(v as usize).copied())
                    .collect();
                (pts.len() == ids.len()).then(|| (Tree::new_from_slice(&pts), ids.to_vec()))
            })
            .collect();
        Ok(Matcher {
            mode,
            segments,
            all: Tree::new_from_slice(colors),
        })
    }

    /// The search mode.
    pub fn mode(&self) -> MatchMode {
        self.mode
    }

    /// The vertex nearest to `c` in correspondence space (within `label`'s vertices in segment
    /// mode) and its Euclidean distance; `None` when the label has no vertices.
    pub fn nearest(&self, label: u8, c: [f32; 3]) -> Option<(u32, f32)> {
        match self.mode {
            MatchMode::Segment => {
                let (tree, ids) = self.segments.get(label as usize)?.as_ref()?;
                let nn = tree.nearest_one::<SquaredEuclidean>(&c);
                Some((*ids.get(nn.item as usize)?, nn.distance.max(0.0).sqrt()))
            }
            MatchMode::Unconstrained => {
                let nn = self.all.nearest_one::<SquaredEuclidean>(&c);
                Some((nn.item, nn.distance.max(0.0).sqrt()))
            }
        }
    }

    /// Matches one labelled hand against the frame's depth: C3d (after t_d, t_n and
    /// `max_distance`), C2d, the median depth, and counts of what was dropped.
    pub fn match_hand(
        &self,
        hand: &LabelledHand,
        depth: &Image<u16>,
        intr: &Intrinsics,
        cfg: &MatchConfig,
    ) -> Result<(HandMatches, MatchStats), MatchError> {
        if depth.size() != (intr.width, intr.height) {
            return Err(MatchError::DepthSize {
                depth: depth.size(),
                intr: (intr.width, intr.height),
            });
        }
        let b = hand.detection.bbox;
        let (w, h) = depth.size();
        if b.x1 > w || b.y1 > h || hand.labels.size() != (b.width(), b.height()) {
            return Err(MatchError::BadBox {
                side: hand.detection.side.name(),
                bbox: (b.x0, b.y0, b.x1, b.y1),
                crop: hand.labels.size(),
                frame: (w, h),
            });
        }
        let mut stats = MatchStats::default();
        let labelled = |u: u32, v: u32| {
            hand.labels
                .get(u - b.x0, v - b.y0)
                .copied()
                .filter(|&l| l != LabelledHand::INVALID)
        };
        let mm = |u: u32, v: u32| depth.get(u, v).copied().filter(|&d| d != 0);
        // Median hand depth over every labelled pixel (§3.2: the reference of t_d).
        let mut zs: Vec<u16> = Vec::with_capacity(hand.labels.len());
        for v in b.y0..b.y1 {
            for u in b.x0..b.x1 {
                if labelled(u, v).is_some() {
                    stats.labelled += 1;
                    if let Some(d) = mm(u, v) {
                        zs.push(d);
                    }
                }
            }
        }
        stats.with_depth = zs.len() as u32;
        let median_depth = median_mm(&mut zs).map_or(0.0, |d| d * METRES_PER_MM as f32);

        let stride = self.grid_stride(hand, cfg);
        stats.stride = stride;
        let cam = Backproject::new(depth, intr);
        let mut c3d = Vec::new();
        for v in (first_on_grid(b.y0, stride)..b.y1).step_by(stride as usize) {
            for u in (first_on_grid(b.x0, stride)..b.x1).step_by(stride as usize) {
                let Some(label) = labelled(u, v) else { continue };
                stats.candidates += 1;
                let Some(p) = cam.point(u as i64, v as i64) else {
                    stats.no_depth += 1;
                    continue;
                };
                let n = cam.normal(u as i64, v as i64, p);
                if (p[2] - median_depth).abs() > cfg.t_depth {
                    stats.depth_gate += 1;
                    continue;
                }
                // A missing neighbour gives a zero normal, which this gate drops too.
                if n[2].abs() < cfg.t_normal {
                    stats.normal_gate += 1;
                    continue;
                }
                let f = hand
                    .detection
                    .correspondence
                    .get(u - b.x0, v - b.y0)
                    .copied()
                    .unwrap_or([f32::NAN; 3]);
                let Some((vertex, distance)) = self.nearest(label, f) else {
                    stats.no_vertex += 1;
                    continue;
                };
                if cfg.max_distance > 0.0 && distance > cfg.max_distance {
                    stats.too_far += 1;
                    continue;
                }
                c3d.push(Match3d {
                    pixel: [u, v],
                    point: p,
                    normal: n,
                    vertex,
                    label,
                    distance,
                });
            }
        }
        stats.matched = c3d.len() as u32;
        let c2d = self.c2d(hand, cfg.c2d_stride.max(1));
        Ok((
            HandMatches {
                labelled: hand.clone(),
                c3d,
                c2d,
                median_depth,
                filters: cfg.filters(),
            },
            stats,
        ))
    }

    /// The C3d grid step: `cfg.stride`, grown until the hand's labelled grid pixels fit
    /// `cfg.max_points` (the fit's cost grows with |C3d|; §4 needs ~1–3k points, not 20k).
    fn grid_stride(&self, hand: &LabelledHand, cfg: &MatchConfig) -> u32 {
        let b = hand.detection.bbox;
        let mut s = cfg.stride.max(1);
        if cfg.max_points == 0 {
            return s;
        }
        let count = |s: u32| {
            let mut n = 0usize;
            for v in (first_on_grid(b.y0, s)..b.y1).step_by(s as usize) {
                for u in (first_on_grid(b.x0, s)..b.x1).step_by(s as usize) {
                    if hand
                        .labels
                        .get(u - b.x0, v - b.y0)
                        .is_some_and(|&l| l != LabelledHand::INVALID)
                    {
                        n += 1;
                    }
                }
            }
            n
        };
        while s < 64 && count(s) > cfg.max_points {
            s += 1;
        }
        s
    }

    /// C2d: the labelled pixels on the `stride` grid with their F (paper §4, E2d).
    fn c2d(&self, hand: &LabelledHand, stride: u32) -> Vec<Match2d> {
        let b = hand.detection.bbox;
        let mut out = Vec::new();
        for v in (first_on_grid(b.y0, stride)..b.y1).step_by(stride as usize) {
            for u in (first_on_grid(b.x0, stride)..b.x1).step_by(stride as usize) {
                let (x, y) = (u - b.x0, v - b.y0);
                let Some(&label) = hand.labels.get(x, y) else {
                    continue;
                };
                if label == LabelledHand::INVALID {
                    continue;
                }
                if let Some(&target) = hand.detection.correspondence.get(x, y) {
                    out.push(Match2d {
                        pixel: [u, v],
                        target,
                        label,
                    });
                }
            }
        }
        out
    }
}

/// The first coordinate ≥ `start` on a grid of step `s` anchored at 0.
fn first_on_grid(start: u32, s: u32) -> u32 {
    start.div_ceil(s) * s
}

/// Median of depths in mm (the lower middle for an even count); `None` when empty.
fn median_mm(zs: &mut [u16]) -> Option<f32> {
    if zs.is_empty() {
        return None;
    }
    let mid = (zs.len() - 1) / 2;
    let (_, m, _) = zs.select_nth_unstable(mid);
    Some(*m as f32)
}

/// Back-projection of single depth pixels: only the C3d grid pixels and their 4-neighbours are
/// touched, not the whole box (a third of the stage's time at stride 3 otherwise).
struct Backproject<'a> {
    depth: &'a Image<u16>,
    inv_fx: f32,
    inv_fy: f32,
    cx: f32,
    cy: f32,
}

impl<'a> Backproject<'a> {
    fn new(depth: &'a Image<u16>, intr: &Intrinsics) -> Self {
        Backproject {
            depth,
            inv_fx: 1.0 / intr.fx as f32,
            inv_fy: 1.0 / intr.fy as f32,
            cx: intr.cx as f32,
            cy: intr.cy as f32,
        }
    }

    /// The camera-frame point (m) of pixel (u, v); `None` outside the image or without depth.
    fn point(&self, u: i64, v: i64) -> Option<[f32; 3]> {
        let (uu, vv) = (u32::try_from(u).ok()?, u32::try_from(v).ok()?);
        let d = *self.depth.get(uu, vv)?;
        (d != 0).then(|| {
            let z = f32::from(d) * METRES_PER_MM as f32;
            [
                (u as f32 - self.cx) * z * self.inv_fx,
                (v as f32 - self.cy) * z * self.inv_fy,
                z,
            ]
        })
    }

    /// The unit normal at pixel (u, v) with point `c`, exactly as
    /// [`sharpy_geometry::normals_from_points`] computes it: `(P(u+1,v) − P(u−1,v)) × (P(u,v+1) −
    /// P(u,v−1))`, facing the camera; `[0; 3]` where a 4-neighbour is missing or at the image border.
    fn normal(&self, u: i64, v: i64, c: [f32; 3]) -> [f32; 3] {
        let (w, h) = (self.depth.width() as i64, self.depth.height() as i64);
        if u == 0 || v == 0 || u + 1 >= w || v + 1 >= h {
            return [0.0; 3];
        }
        let (Some(l), Some(r), Some(t), Some(b)) = (
            self.point(u - 1, v),
            self.point(u + 1, v),
            self.point(u, v - 1),
            self.point(u, v + 1),
        ) else {
            return [0.0; 3];
        };
        let (a, d) = (sub(r, l), sub(b, t));
        let n = [
            a[1] * d[2] - a[2] * d[1],
            a[2] * d[0] - a[0] * d[2],
            a[0] * d[1] - a[1] * d[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len <= 0.0 || !len.is_finite() {
            return [0.0; 3];
        }
        // Orient towards the camera: the viewing ray to the pixel is +c.
        let s = if n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.0 {
            -1.0 / len
        } else {
            1.0 / len
        };
        n.map(|x| x * s)
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
