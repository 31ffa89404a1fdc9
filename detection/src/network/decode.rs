//! Decoding the two output layouts into instances in the network's input frame (normalised
//! coordinates), and mapping an instance back to a full-frame [`DetectedHand`].
//!
//! Everything here is plain arithmetic on `f32` slices, independent of tract, so it is tested on
//! its own (`detection/tests/network_decode.rs`, against a numpy reference).

use sharpy_geometry::Image;
use sharpy_hand::Side;
use sharpy_messages::{BBox, DetectedHand};

/// A dense map of `channels` planes of `width × height` values, channel-major (NCHW without N).
#[derive(Clone, Debug, PartialEq)]
pub struct Planes {
    /// Number of planes.
    pub channels: usize,
    /// Plane width.
    pub width: usize,
    /// Plane height.
    pub height: usize,
    /// `channels · height · width` values.
    pub data: Vec<f32>,
}

impl Planes {
    /// Value of plane `c` at (x, y) (no bounds check beyond the slice's).
    pub fn at(&self, c: usize, x: usize, y: usize) -> f32 {
        self.data
            .get((c * self.height + y) * self.width + x)
            .copied()
            .unwrap_or(0.0)
    }

    /// Bilinear sample of plane `c` at normalised (u, v) ∈ [0, 1]² (pixel centres at (i + ½)/n).
    pub fn sample(&self, c: usize, u: f32, v: f32) -> f32 {
        Bilinear::new(self.width, self.height, u, v).map_or(0.0, |b| self.sample_at(c, &b))
    }

    /// Plane `c` at the sample point `b` (made for planes of this size).
    pub fn sample_at(&self, c: usize, b: &Bilinear) -> f32 {
        let at = |i: usize| {
            self.data
                .get(c * self.width * self.height + i)
                .copied()
                .unwrap_or(0.0)
        };
        let top = at(b.i00) * (1.0 - b.ax) + at(b.i00 + b.dx) * b.ax;
        let bottom = at(b.i00 + b.dy) * (1.0 - b.ax) + at(b.i00 + b.dy + b.dx) * b.ax;
        top * (1.0 - b.ay) + bottom * b.ay
    }
}

/// Where a bilinear sample of a `width × height` plane reads, and with what weights: computed
/// once per point for all the planes sampled there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bilinear {
    /// Index of the top-left neighbour within a plane.
    i00: usize,
    /// Offsets to the right and the lower neighbour (0 at the last column or row: clamped).
    dx: usize,
    dy: usize,
    /// Weights of the right and the lower neighbour.
    ax: f32,
    ay: f32,
}

impl Bilinear {
    /// The sample point at normalised (u, v) ∈ [0, 1]² (pixel centres at (i + ½)/n, clamped to
    /// the plane); `None` for an empty plane.
    pub fn new(width: usize, height: usize, u: f32, v: f32) -> Option<Self> {
        if width == 0 || height == 0 {
            return None;
        }
        Some(Self::from_axes(width, Axis::new(width, u), Axis::new(height, v)))
    }

    /// The sample point of a `width`-wide plane at the column and row `x` and `y` give.
    pub fn from_axes(width: usize, x: Axis, y: Axis) -> Self {
        Self {
            i00: y.index * width + x.index,
            dx: x.step,
            dy: y.step * width,
            ax: x.weight,
            ay: y.weight,
        }
    }
}

/// One axis of a [`Bilinear`] sample: the sample is separable, so a row of points shares its row
/// part and a column its column part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    /// The lower neighbour's index along the axis.
    index: usize,
    /// 1 to the upper neighbour, 0 at the last one (clamped).
    step: usize,
    /// The upper neighbour's weight.
    weight: f32,
}

impl Axis {
    /// The axis part of normalised `t` ∈ [0, 1] over `n ≥ 1` samples (centres at (i + ½)/n).
    pub fn new(n: usize, t: f32) -> Self {
        let f = (t * n as f32 - 0.5).clamp(0.0, n.saturating_sub(1) as f32);
        // Truncation is the floor here (f ≥ 0), and needs no libm call.
        let index = f as usize;
        Self {
            index,
            step: usize::from(index + 1 < n),
            weight: f - index as f32,
        }
    }
}

/// One hand found by the network, in the network input's normalised coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// Left (class 1) or right (class 2).
    pub side: Side,
    /// Class probability in [0, 1].
    pub score: f32,
    /// `[x0, y0, x1, y1]`, normalised to [0, 1] over the network input.
    pub bbox: [f32; 4],
    /// Mask probability over the network input (one plane; 0 outside the instance).
    pub mask: Planes,
}

/// Decoding settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecodeConfig {
    /// Minimum class probability of a detection.
    pub score_threshold: f32,
    /// Boxes of one class overlapping more than this (IoU) are suppressed.
    pub nms_iou: f32,
    /// At most this many hands, the highest scores.
    pub max_hands: usize,
    /// `dense` layout: a side's hand is dropped when it has fewer pixels than this fraction of the
    /// other side's hand (a stray or confused patch, not a second hand).
    pub min_relative_size: f32,
    /// `dense` layout, hands guided by a landmark model: whose side they get.
    pub guided_sides: GuidedSides,
}

/// Whose side a hand guided by a landmark model gets ([`fuse_sides`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum GuidedSides {
    /// The landmark model's.
    Landmarks,
    /// The network's where it is decided, the landmark model's elsewhere.
    #[default]
    Fused,
}

sharpy_core::choice_names!(GuidedSides {
    Landmarks => "landmarks",
    Fused => "fused",
});

/// Default of [`DecodeConfig::min_relative_size`] (the `network` node's `min_relative_size`).
pub const DEFAULT_MIN_RELATIVE_SIZE: f64 = 0.15;

impl Default for DecodeConfig {
    fn default() -> Self {
        DecodeConfig {
            score_threshold: 0.5,
            nms_iou: 0.5,
            max_hands: 2,
            min_relative_size: DEFAULT_MIN_RELATIVE_SIZE as f32,
            guided_sides: GuidedSides::default(),
        }
    }
}

/// `dense` layout: a side's component that is smaller than the other side's by this factor…
const EMBEDDED_MAX_RELATIVE_SIZE: f32 = 0.5;
/// …and has more than this fraction of its outer border on the other side's component lies inside
/// that hand: a patch of it whose side the network confused, dropped.
const EMBEDDED_MIN_SHARED_BORDER: f32 = 0.5;

fn side_of(class: usize) -> Side {
    if class == 1 { Side::Left } else { Side::Right }
}

/// What the dense decoder knows beside the logits, to tell a hand partly hidden behind the other
/// from a patch of the other whose side the network confused.
#[derive(Clone, Copy, Debug, Default)]
pub struct DenseCues<'a> {
    /// The registered depth at each logits pixel (m, 0 = not measured; row-major, the logits'
    /// width × height), or none.
    pub depth: Option<&'a [f32]>,
    /// Whether the previous frame had a left and a right hand (`[left, right]`).
    pub tracked: [bool; 2],
}

/// `dense` layout: a smaller side's component whose median depth lies at least this much (m)
/// beyond the other side's is the visible part of a hand behind the other, not a patch of it (a
/// confused patch lies on the surface of the hand around it)…
pub const OCCLUDED_MIN_DEPTH_STEP_M: f32 = 0.02;
/// …judged when each has at least this many measured pixels.
const OCCLUDED_MIN_PIXELS: usize = 6;

/// A hand another detector found (a landmark model), that the dense decoding takes as given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guide {
    /// Its side.
    pub side: Side,
    /// Its score.
    pub score: f32,
    /// Its box `[x0, y0, x1, y1]`, normalised to [0, 1] over the network input.
    pub bbox: [f32; 4],
}

/// Where the network's reading of a guided hand's side counts as decided: its left share at most
/// this far from 0 or 1 (three quarters of the box's hand probability on one side).
pub const DECIDED_SIDE_SHARE: f32 = 0.25;

/// The pixels (x, y) of `logits` whose centres lie in `bbox` (normalised `[x0, y0, x1, y1]`,
/// half-open), with their softmax (background, left, right).
fn box_probabilities<'a>(
    logits: &'a Planes,
    bbox: &'a [f32; 4],
) -> impl Iterator<Item = (usize, usize, [f32; 3])> + 'a {
    let (w, h) = (logits.width, logits.height);
    (0..h)
        .filter(move |&y| {
            let v = (y as f32 + 0.5) / h as f32;
            v >= bbox[1] && v < bbox[3]
        })
        .flat_map(move |y| {
            (0..w)
                .filter(move |&x| {
                    let u = (x as f32 + 0.5) / w as f32;
                    u >= bbox[0] && u < bbox[2]
                })
                .map(move |x| (x, y, softmax3([0, 1, 2].map(|c| logits.at(c, x, y)))))
        })
}

/// The network's reading of each guide's side: the share of the hand probability in its box that
/// the left channel holds, Σ P(left) / Σ (P(left) + P(right)) over the box's pixels; `None` for a
/// box with no hand probability (or outside the logits).
pub fn left_shares(logits: &Planes, guides: &[Guide]) -> Vec<Option<f32>> {
    guides
        .iter()
        .map(|g| {
            let (mut left, mut both) = (0f64, 0f64);
            for (_, _, p) in box_probabilities(logits, &g.bbox) {
                left += f64::from(p[1]);
                both += f64::from(p[1] + p[2]);
            }
            (both > 0.0 && (left / both).is_finite()).then(|| (left / both) as f32)
        })
        .collect()
}

/// Gives each guide the side the network reads where that reading is decided
/// ([`DECIDED_SIDE_SHARE`]), keeping the guide's own elsewhere; then, of two guides left on one
/// side, one whose side the network left undecided takes the other side. A landmark model may
/// read a side backwards where the network does not (MediaPipe on synthetic renders), and the
/// network may be undecided where the landmark model is not.
pub fn fuse_sides(guides: &mut [Guide], shares: &[Option<f32>]) {
    let read = |share: Option<f32>| match share {
        Some(s) if s >= 1.0 - DECIDED_SIDE_SHARE => Some(Side::Left),
        Some(s) if s <= DECIDED_SIDE_SHARE => Some(Side::Right),
        _ => None,
    };
    let decided: Vec<Option<Side>> = shares.iter().map(|&s| read(s)).collect();
    for (g, d) in guides.iter_mut().zip(&decided) {
        if let Some(side) = d {
            g.side = *side;
        }
    }
    if let ([a, b], [da, db]) = (&mut *guides, decided.as_slice())
        && a.side == b.side
    {
        match (da, db) {
            (Some(_), None) => b.side = a.side.other(),
            (None, Some(_)) => a.side = b.side.other(),
            _ => {}
        }
    }
}

/// `dense` layout guided by hands found elsewhere: per guide, the mask is the probability that a
/// pixel is a hand at all, 1 − softmax(background), inside the guide's box and zero outside; the
/// side and the score are the guide's (the caller may first fuse the sides with the network's
/// reading, [`fuse_sides`]).
pub fn decode_guided(logits: &Planes, guides: &[Guide]) -> Vec<Instance> {
    let (w, h) = (logits.width, logits.height);
    guides
        .iter()
        .map(|g| {
            let mut data = vec![0f32; w * h];
            for (x, y, p) in box_probabilities(logits, &g.bbox) {
                data[y * w + x] = p[1] + p[2];
            }
            Instance {
                side: g.side,
                score: g.score,
                bbox: g.bbox,
                mask: Planes {
                    channels: 1,
                    width: w,
                    height: h,
                    data,
                },
            }
        })
        .collect()
}

/// `dense` layout: argmax over `logits` (3 planes: background, left, right); per side the largest
/// 4-connected component of pixels whose argmax is that side; score = mean softmax probability of
/// the side over the component; box = the component's pixel bounds. When both sides have one, the
/// smaller is dropped if it has fewer than `min_relative_size` times the other's pixels, or if it
/// is under half the other's size and more than half of its outer border touches the other (a
/// patch of one hand labelled with the wrong side: "largest component per side" alone would turn
/// it into a false second hand) — unless its side had a hand in the previous frame and it lies
/// behind the other (median depths [`OCCLUDED_MIN_DEPTH_STEP_M`] apart or more): a tracked hand
/// going behind the other stays, however little of it shows.
pub fn decode_dense(logits: &Planes, cues: &DenseCues, cfg: &DecodeConfig) -> Vec<Instance> {
    let (w, h) = (logits.width, logits.height);
    let n = w * h;
    let mut class = vec![0u8; n];
    let logits_at = |i: usize| [0, 1, 2].map(|c| logits.at(c, i % w, i / w));
    for (i, cl) in class.iter_mut().enumerate() {
        let l = logits_at(i);
        let mut best = 0;
        for c in [1usize, 2] {
            if l[c] > l[best] {
                best = c;
            }
        }
        *cl = best as u8;
    }
    let mut out = Vec::new();
    let mut label = vec![u32::MAX; n];
    let mut largest: [Option<(u32, Vec<usize>)>; 2] = [None, None];
    for c in 1..3u8 {
        for start in 0..n {
            if class[start] != c || label[start] != u32::MAX {
                continue;
            }
            let comp = flood(&class, &mut label, start, w, h, c, start as u32);
            let best = &mut largest[c as usize - 1];
            if best.as_ref().is_none_or(|b| comp.len() > b.1.len()) {
                *best = Some((start as u32, comp));
            }
        }
    }
    if let Some(k) = false_second_hand(&largest, &label, w, h, cues, cfg.min_relative_size) {
        largest[k] = None;
    }
    for (k, best) in largest.into_iter().enumerate() {
        let c = k as u8 + 1;
        let Some((_, comp)) = best else { continue };
        // Softmax only where it is read: the component's own pixels.
        let score = comp
            .iter()
            .map(|&i| softmax3(logits_at(i))[c as usize])
            .sum::<f32>()
            / comp.len() as f32;
        if score < cfg.score_threshold {
            continue;
        }
        let mut mask = vec![0f32; n];
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for &i in &comp {
            mask[i] = 1.0;
            let (x, y) = (i % w, i / w);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x + 1);
            y1 = y1.max(y + 1);
        }
        out.push(Instance {
            side: side_of(c as usize),
            score,
            bbox: [
                x0 as f32 / w as f32,
                y0 as f32 / h as f32,
                x1 as f32 / w as f32,
                y1 as f32 / h as f32,
            ],
            mask: Planes {
                channels: 1,
                width: w,
                height: h,
                data: mask,
            },
        });
    }
    finish(out, cfg.max_hands)
}

/// Which of the two sides' largest components (`(flood id, pixels)`) is a stray or confused patch
/// rather than a second hand (see [`decode_dense`]), if one is.
fn false_second_hand(
    largest: &[Option<(u32, Vec<usize>)>; 2],
    label: &[u32],
    w: usize,
    h: usize,
    cues: &DenseCues,
    min_relative_size: f32,
) -> Option<usize> {
    let [Some(a), Some(b)] = largest else { return None };
    let (small, (own, comp), (big_id, big)) = if a.1.len() < b.1.len() {
        (0, a, b)
    } else {
        (1, b, a)
    };
    let (size, big_size) = (comp.len() as f32, big.len() as f32);
    let stray = size < min_relative_size * big_size;
    let may_be_embedded = size < EMBEDDED_MAX_RELATIVE_SIZE * big_size;
    if !stray && !may_be_embedded {
        return None;
    }
    // Hidden behind the other hand: its side was there a frame ago and its pixels lie farther than
    // the other's (medians; depth at the occluding edge itself is often missing or flying).
    let hidden_behind = cues.tracked[small]
        && cues
            .depth
            .is_some_and(|z| match (median_depth(z, comp), median_depth(z, big)) {
                (Some(a), Some(b)) => a - b >= OCCLUDED_MIN_DEPTH_STEP_M,
                _ => false,
            });
    if hidden_behind {
        return None;
    }
    let (mut border, mut shared) = (0usize, 0usize);
    for &i in comp {
        let (x, y) = (i % w, i / w);
        let neighbours = [
            (x > 0).then(|| i - 1),
            (x + 1 < w).then(|| i + 1),
            (y > 0).then(|| i - w),
            (y + 1 < h).then(|| i + w),
        ];
        for j in neighbours.into_iter().flatten() {
            if label[j] != *own {
                border += 1;
                shared += (label[j] == *big_id) as usize;
            }
        }
    }
    let embedded = may_be_embedded && shared as f32 > EMBEDDED_MIN_SHARED_BORDER * border as f32;
    (stray || embedded).then_some(small)
}

/// The upper median of the measured depths (> 0) at `pixels`, if at least
/// [`OCCLUDED_MIN_PIXELS`] are measured.
fn median_depth(z: &[f32], pixels: &[usize]) -> Option<f32> {
    let mut v: Vec<f32> = pixels
        .iter()
        .filter_map(|&i| z.get(i).copied())
        .filter(|&d| d > 0.0)
        .collect();
    if v.len() < OCCLUDED_MIN_PIXELS {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, f32::total_cmp).1)
}

fn flood(class: &[u8], label: &mut [u32], start: usize, w: usize, h: usize, c: u8, id: u32) -> Vec<usize> {
    let mut comp = Vec::new();
    let mut stack = vec![start];
    label[start] = id;
    while let Some(i) = stack.pop() {
        comp.push(i);
        let (x, y) = (i % w, i / w);
        let mut push = |j: usize| {
            if class[j] == c && label[j] == u32::MAX {
                label[j] = id;
                stack.push(j);
            }
        };
        if x > 0 {
            push(i - 1);
        }
        if x + 1 < w {
            push(i + 1);
        }
        if y > 0 {
            push(i - w);
        }
        if y + 1 < h {
            push(i + w);
        }
    }
    comp
}

fn softmax3(l: [f32; 3]) -> [f32; 3] {
    let m = l[0].max(l[1]).max(l[2]);
    // exp of a logit gap beyond −80 would be subnormal (e^−87 is f32's smallest normal): libm's
    // underflow path and subnormal division cost ~100× a plain exp, and the sum, ≥ 1 from the
    // maximum's own term, cannot tell e^−80 from e^−100.
    let e = [0, 1, 2].map(|c| (l[c] - m).max(-80.0).exp());
    let s = e[0] + e[1] + e[2];
    [e[0] / s, e[1] / s, e[2] / s]
}

/// Highest scores first, at most `max_hands`, then ordered left first (stable by score).
fn finish(mut out: Vec<Instance>, max_hands: usize) -> Vec<Instance> {
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    out.truncate(max_hands);
    out.sort_by_key(|i| i.side != Side::Left);
    out
}

/// The raw `yolact` tensors of one image (batch dimension dropped).
#[derive(Clone, Debug, PartialEq)]
pub struct YolactRaw {
    /// Number of priors P.
    pub priors_count: usize,
    /// Number of prototypes K.
    pub k: usize,
    /// Prototype grid height Hp.
    pub proto_height: usize,
    /// Prototype grid width Wp.
    pub proto_width: usize,
    /// `loc` [P, 4]: (dx, dy, dw, dh) offsets.
    pub loc: Vec<f32>,
    /// `conf` [P, 3]: logits of background, left, right.
    pub conf: Vec<f32>,
    /// `mask_coeff` [P, K].
    pub mask_coeff: Vec<f32>,
    /// `proto` [Hp, Wp, K].
    pub proto: Vec<f32>,
    /// `priors` [P, 4]: (cx, cy, w, h), normalised.
    pub priors: Vec<f32>,
}

/// IoU of two `[x0, y0, x1, y1]` boxes.
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// `yolact` layout: SSD box decoding with variances (0.1, 0.2), softmax over `conf`, per class
/// (left, right) a score threshold and greedy NMS, the `max_hands` best overall; mask =
/// sigmoid(proto · coeff) on the prototype grid, zero at cells whose centre lies outside the box.
pub fn decode_yolact(raw: &YolactRaw, cfg: &DecodeConfig) -> Vec<Instance> {
    let p = raw.priors_count;
    let get4 = |v: &[f32], i: usize| -> [f32; 4] {
        let s = v.get(i * 4..i * 4 + 4).unwrap_or(&[0.0; 4]);
        [s[0], s[1], s[2], s[3]]
    };
    let boxes: Vec<[f32; 4]> = (0..p)
        .map(|i| {
            let (l, pr) = (get4(&raw.loc, i), get4(&raw.priors, i));
            let cx = pr[0] + l[0] * 0.1 * pr[2];
            let cy = pr[1] + l[1] * 0.1 * pr[3];
            let w = pr[2] * (l[2] * 0.2).exp();
            let h = pr[3] * (l[3] * 0.2).exp();
            [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0].map(|v| v.clamp(0.0, 1.0))
        })
        .collect();
    let probs: Vec<[f32; 3]> = (0..p)
        .map(|i| {
            let s = raw.conf.get(i * 3..i * 3 + 3).unwrap_or(&[1.0, 0.0, 0.0]);
            softmax3([s[0], s[1], s[2]])
        })
        .collect();
    let mut kept: Vec<(f32, usize, usize)> = Vec::new();
    for c in [1usize, 2] {
        let mut cand: Vec<usize> = (0..p).filter(|&i| probs[i][c] > cfg.score_threshold).collect();
        cand.sort_by(|&a, &b| probs[b][c].total_cmp(&probs[a][c]));
        let mut chosen: Vec<usize> = Vec::new();
        for i in cand {
            if chosen.iter().all(|&q| iou(&boxes[i], &boxes[q]) <= cfg.nms_iou) {
                chosen.push(i);
            }
        }
        kept.extend(chosen.into_iter().map(|i| (probs[i][c], c, i)));
    }
    kept.sort_by(|a, b| b.0.total_cmp(&a.0));
    kept.truncate(cfg.max_hands);
    let out = kept
        .into_iter()
        .map(|(score, c, i)| Instance {
            side: side_of(c),
            score,
            bbox: boxes[i],
            mask: yolact_mask(raw, i, &boxes[i]),
        })
        .collect();
    finish(out, cfg.max_hands)
}

fn yolact_mask(raw: &YolactRaw, prior: usize, b: &[f32; 4]) -> Planes {
    let (w, h, k) = (raw.proto_width, raw.proto_height, raw.k);
    let coeff = raw.mask_coeff.get(prior * k..prior * k + k).unwrap_or(&[]);
    let mut data = vec![0f32; w * h];
    for y in 0..h {
        let v = (y as f32 + 0.5) / h as f32;
        for x in 0..w {
            let u = (x as f32 + 0.5) / w as f32;
            if u < b[0] || u >= b[2] || v < b[1] || v >= b[3] {
                continue;
            }
            let base = (y * w + x) * k;
            let proto = raw.proto.get(base..base + k).unwrap_or(&[]);
            let dot: f32 = proto.iter().zip(coeff).map(|(a, c)| a * c).sum();
            data[y * w + x] = 1.0 / (1.0 + (-dot).exp());
        }
    }
    Planes {
        channels: 1,
        width: w,
        height: h,
        data,
    }
}

/// A region of the frame that was fed to the network (resized to the input size).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Roi {
    /// Left edge (px, full frame).
    pub x0: f32,
    /// Top edge (px).
    pub y0: f32,
    /// Width (px).
    pub width: f32,
    /// Height (px).
    pub height: f32,
}

impl Roi {
    /// Whether this region is a part of a `frame_width × frame_height` frame rather than all of
    /// it (the network saw a crop).
    pub fn is_crop_of(&self, frame_width: u32, frame_height: u32) -> bool {
        self.width < frame_width as f32 || self.height < frame_height as f32
    }
}

/// Maps an instance back to the full frame: box from the normalised box through `roi` (rounded
/// outwards, clipped to the frame); mask = the instance mask sampled bilinearly at each pixel
/// centre ≥ 0.5 (and inside the instance box); F = `correspondence` (3 planes) sampled there,
/// clamped to [0, 1], zero off the mask. `None` when the box is empty in the frame.
pub fn to_detected(
    inst: &Instance,
    correspondence: &Planes,
    roi: &Roi,
    frame_width: u32,
    frame_height: u32,
) -> Option<DetectedHand> {
    let fx = |u: f32| roi.x0 + u * roi.width;
    let fy = |v: f32| roi.y0 + v * roi.height;
    let clip = |v: f32, max: u32| (v.max(0.0) as u32).min(max);
    let bbox = BBox {
        x0: clip(fx(inst.bbox[0]).floor(), frame_width),
        y0: clip(fy(inst.bbox[1]).floor(), frame_height),
        x1: clip(fx(inst.bbox[2]).ceil(), frame_width),
        y1: clip(fy(inst.bbox[3]).ceil(), frame_height),
    };
    if bbox.width() == 0 || bbox.height() == 0 || roi.width <= 0.0 || roi.height <= 0.0 {
        return None;
    }
    let mut mask = Image::new(bbox.width(), bbox.height(), 0u8);
    let mut corr = Image::new(bbox.width(), bbox.height(), [0f32; 3]);
    let (mw, mh) = (inst.mask.width, inst.mask.height);
    let same_size = (correspondence.width, correspondence.height) == (mw, mh);
    // The sample is separable: each column's and each row's part once, for the points of the
    // instance's box.
    let axis = |pixel: u32, origin: f32, extent: f32, lo: f32, hi: f32, n: usize| {
        let t = (pixel as f32 + 0.5 - origin) / extent;
        (t >= lo && t < hi).then(|| (t, Axis::new(n, t)))
    };
    let cols: Vec<_> = (bbox.x0..bbox.x1)
        .map(|x| axis(x, roi.x0, roi.width, inst.bbox[0], inst.bbox[2], mw))
        .collect();
    // An empty mask plane samples nothing: the hand keeps an empty mask.
    let rows = if mw == 0 || mh == 0 {
        0..0
    } else {
        bbox.y0..bbox.y1
    };
    for y in rows {
        let Some((v, row)) = axis(y, roi.y0, roi.height, inst.bbox[1], inst.bbox[3], mh) else {
            continue;
        };
        for (x, col) in (bbox.x0..bbox.x1).zip(&cols) {
            let Some((u, col)) = *col else { continue };
            // The mask and F are planes of the network's input size: one sample point for all.
            let b = Bilinear::from_axes(mw, col, row);
            if inst.mask.sample_at(0, &b) < 0.5 {
                continue;
            }
            let f = [0, 1, 2].map(|c| {
                let p = if same_size {
                    correspondence.sample_at(c, &b)
                } else {
                    correspondence.sample(c, u, v)
                };
                p.clamp(0.0, 1.0)
            });
            mask.set(x - bbox.x0, y - bbox.y0, 255);
            corr.set(x - bbox.x0, y - bbox.y0, f);
        }
    }
    Some(DetectedHand {
        side: inst.side,
        score: inst.score,
        bbox,
        mask,
        correspondence: corr,
        detector: None,
        landmarks: None,
    })
}

#[cfg(test)]
mod guided_side_tests {
    use super::*;

    /// 4 × 2 logits: the left half reads "left hand" with logit margin `l`, the right half "right
    /// hand" with margin `r` (negative margins read the other side).
    fn halves(l: f32, r: f32) -> Planes {
        let (w, h) = (4, 2);
        let mut data = vec![0f32; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let m = if x < 2 { l } else { -r };
                data[(w * h) + y * w + x] = 5.0 + m / 2.0;
                data[2 * (w * h) + y * w + x] = 5.0 - m / 2.0;
            }
        }
        Planes {
            channels: 3,
            width: w,
            height: h,
            data,
        }
    }

    fn guide(side: Side, x0: f32, x1: f32) -> Guide {
        Guide {
            side,
            score: 0.9,
            bbox: [x0, 0.0, x1, 1.0],
        }
    }

    #[test]
    fn a_decided_network_overrides_a_side_read_backwards() {
        let logits = halves(6.0, 6.0);
        let mut gs = [guide(Side::Right, 0.0, 0.5), guide(Side::Left, 0.5, 1.0)];
        let shares = left_shares(&logits, &gs);
        assert!(
            shares[0].unwrap() > 0.99 && shares[1].unwrap() < 0.01,
            "{shares:?}"
        );
        fuse_sides(&mut gs, &shares);
        assert_eq!((gs[0].side, gs[1].side), (Side::Left, Side::Right));
    }

    #[test]
    fn an_undecided_network_keeps_the_guides_side_and_resolves_a_clash() {
        // Left half decided "left", right half undecided (logits equal).
        let logits = halves(6.0, 0.0);
        let mut gs = [guide(Side::Right, 0.0, 0.5), guide(Side::Right, 0.5, 1.0)];
        let shares = left_shares(&logits, &gs);
        assert!((shares[1].unwrap() - 0.5).abs() < 1e-3);
        fuse_sides(&mut gs, &shares);
        assert_eq!((gs[0].side, gs[1].side), (Side::Left, Side::Right));
        // Both undecided: the guides' sides stand, even if they agree.
        let logits = halves(0.0, 0.0);
        let mut gs = [guide(Side::Left, 0.0, 0.5), guide(Side::Left, 0.5, 1.0)];
        let shares = left_shares(&logits, &gs);
        fuse_sides(&mut gs, &shares);
        assert_eq!((gs[0].side, gs[1].side), (Side::Left, Side::Left));
    }

    #[test]
    fn a_box_outside_the_logits_has_no_reading() {
        let logits = halves(6.0, 6.0);
        let gs = [guide(Side::Left, 2.0, 3.0)];
        assert_eq!(left_shares(&logits, &gs), vec![None]);
    }
}
