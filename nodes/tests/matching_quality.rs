//! Correspondence quality, measured directly: segment-constrained vs unconstrained matching (paper
//! §3.2) on oracle detections of the `tour` sequence, scored against the rendered ground truth.
//!
//! Per matched pair (p, v) of C3d: is v on the pixel's true segment (d of the clean F) and true
//! finger, and how far (mm) is v at the TRUE pose from the pixel's true surface point (the hand
//! re-rasterised at the true pose: visible triangle and barycentrics). Both matchers see the same
//! detection, so the columns are paired. The run is long (frames × settings), so it is ignored:
//!
//!   cargo test --release -p sharpy-nodes --test matching_quality -- --ignored --nocapture
//!
//! `SHARPY_MQ_FRAMES` (default 60) frames are taken evenly from the 300 of the benchmark's
//! sequence (tour, 640×480, seed 0, sensor noise on); `SHARPY_MQ_ONLY` keeps the settings whose
//! name contains it. The fast test below checks the scoring itself on clean F.

use sharpy_detection::oracle::{Corruption, detect};
use sharpy_geometry::{Image, RasterOptions, Rasterizer};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::segments::{label_finger, label_segment};
use sharpy_hand::{CorrespondenceSpace, HandModel, HandParams, PerSide, Side, Skinner};
use sharpy_messages::{Frame, LabelledHand};
use sharpy_nodes::source::synthetic::{Generator, SynthConfig};
use sharpy_tracking::labels::label_detection;
use sharpy_tracking::matching::{MatchConfig, MatchMode, Matcher};

/// What is true about the right hand of a frame, per pixel.
struct Truth {
    /// Posed vertices (m, camera frame).
    vertices: Vec<[f32; 3]>,
    /// True surface point (m) where this hand is the visible surface, else `None`.
    points: Image<Option<[f32; 3]>>,
    /// d(clean F), 255 off the hand.
    labels: Image<u8>,
}

fn truth(frame: &Frame, model: &HandModel, skinner: &Skinner, space: &CorrespondenceSpace) -> Option<Truth> {
    let gt = frame.ground_truth.as_ref()?;
    let k = gt.hands.iter().position(|h| h.side == Side::Right)?;
    let pose = gt.hands[k].pose.as_ref()?;
    let params = HandParams {
        rot: pose.global_rot,
        trans: pose.trans,
        theta: pose.pose_anatomical,
        betas: pose.betas,
    };
    let mut out = skinner.output();
    skinner.forward_hand(&params, &mut out).ok()?;
    let vertices: Vec<[f32; 3]> = out.vertices.iter().map(|v| v.map(|c| c as f32)).collect();
    let mut raster = Rasterizer::new(RasterOptions::default());
    let vis = raster.render(&vertices, &model.faces, &frame.intrinsics).ok()?;
    let id = (k + 1) as u8;
    let index = gt.hand_index.as_ref()?;
    let corr = gt.correspondence.as_ref()?;
    let (w, h) = index.size();
    // Where another object hides this hand, the hand-only render still shows it: only pixels the
    // frame's own index gives to this hand are scored.
    let points = Image::from_fn(w, h, |x, y| {
        let s = vis.sample(x, y).filter(|_| index.get(x, y) == Some(&id))?;
        let tri = model.faces.get(s.triangle as usize)?;
        let p = tri.map(|v| vertices[v as usize]);
        Some([0, 1, 2].map(|c| s.bary[0] * p[0][c] + s.bary[1] * p[1][c] + s.bary[2] * p[2][c]))
    });
    let labels = Image::from_fn(w, h, |x, y| match (index.get(x, y), corr.get(x, y)) {
        (Some(&i), Some(&f)) if i == id => space.label_of(f),
        _ => 255,
    });
    Some(Truth {
        vertices,
        points,
        labels,
    })
}

/// Scores of one matcher over many frames.
#[derive(Default, Clone)]
struct Score {
    hands: u32,
    pairs: u64,
    /// Pairs whose pixel is not on the true hand (false pixels, blurred edges).
    off_hand: u64,
    /// Of the on-hand pairs: vertex on the true segment / on the true finger.
    segment_ok: u64,
    finger_ok: u64,
    /// Of the on-hand pairs: the pixel's own d(F) is its true segment.
    pixel_label_ok: u64,
    /// On-hand pairs: 3D distance (mm) between the vertex at the true pose and the true point.
    dist: Vec<f32>,
}

impl Score {
    fn on_hand(&self) -> u64 {
        self.pairs - self.off_hand
    }
    fn pct(&self, n: u64) -> f64 {
        100.0 * n as f64 / self.on_hand().max(1) as f64
    }
    fn mean(&self) -> f64 {
        self.dist.iter().map(|&d| d as f64).sum::<f64>() / self.dist.len().max(1) as f64
    }
    fn rms(&self) -> f64 {
        (self.dist.iter().map(|&d| (d as f64).powi(2)).sum::<f64>() / self.dist.len().max(1) as f64).sqrt()
    }
    fn quantile(&self, q: f64) -> f32 {
        let mut d = self.dist.clone();
        if d.is_empty() {
            return f32::NAN;
        }
        d.sort_by(|a, b| a.total_cmp(b));
        d[((d.len() - 1) as f64 * q) as usize]
    }
    fn over(&self, mm: f32) -> f64 {
        100.0 * self.dist.iter().filter(|&&d| d > mm).count() as f64 / self.dist.len().max(1) as f64
    }
}

/// Pairwise comparison on the pixels where the two matchers chose different vertices.
#[derive(Default, Clone)]
struct Diff {
    /// On-hand pixels matched by both.
    both: u64,
    /// Of those, where the vertices differ.
    differ: u64,
    /// Of the differing: only the segment-mode vertex / only the unconstrained one / neither is on
    /// the true segment.
    seg_right: u64,
    unc_right: u64,
    neither: u64,
    /// Of the differing: the unconstrained vertex is on another finger than d(F) says.
    cross_finger: u64,
    /// Sums over the differing pairs: 3D error (mm) of each matcher, distance between the two
    /// vertices (mm), colour distance of each to F.
    err_seg: f64,
    err_unc: f64,
    apart: f64,
    col_seg: f64,
    col_unc: f64,
    /// The segment-mode vertex is the nearer one in 3D.
    seg_nearer: u64,
    /// Sums over the cross-finger pairs: 3D error of each matcher.
    cross_err_seg: f64,
    cross_err_unc: f64,
    /// Of the cross-finger pairs: both d(F) and the unconstrained vertex on finger segments (1–3),
    /// not palm regions — the "in between fingers" case of §3.2 — and the 3D error sums there.
    finger_to_finger: u64,
    f2f_err_seg: f64,
    f2f_err_unc: f64,
}

fn dist_mm(a: [f32; 3], b: [f32; 3]) -> f32 {
    1000.0 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Both matchers against one frame's oracle detection of the right hand; adds to `scores`
/// (segment, unconstrained, and segment with the TRUE labels in place of d(F) — the bound of what
/// the constraint could give with a perfect segmentation) and to `diff` the pairs where the first
/// two disagree on the vertex.
fn score_frame(
    frame: &Frame,
    space: &CorrespondenceSpace,
    matchers: &[Matcher; 2],
    t: &Truth,
    c: &Corruption,
    scores: &mut [Score; 3],
    diff: &mut Diff,
) {
    // The scene has only a right hand: the left space is never read.
    let spaces = PerSide::new(space.clone(), space.clone());
    let Some(det) = detect(frame, &spaces, c, 50)
        .into_iter()
        .find(|d| d.side == Side::Right)
    else {
        return;
    };
    let Ok((lab, _)) = label_detection(space, &det) else {
        return;
    };
    // The true segment wherever the pixel is on the hand (d(F) elsewhere: false pixels).
    let b = det.bbox;
    let mut truly = lab.clone();
    truly.labels = Image::from_fn(b.width(), b.height(), |x, y| {
        let l = lab.labels.get(x, y).copied().unwrap_or(LabelledHand::INVALID);
        match t.labels.get(x + b.x0, y + b.y0) {
            Some(&tl) if l != LabelledHand::INVALID && tl != 255 => tl,
            _ => l,
        }
    });
    let vl = space.vertex_labels();
    let mut c3d = Vec::new();
    let runs = [(&matchers[0], &lab), (&matchers[1], &lab), (&matchers[0], &truly)];
    for ((m, lab), s) in runs.into_iter().zip(scores.iter_mut()) {
        let cfg = MatchConfig {
            mode: m.mode(),
            ..MatchConfig::default()
        };
        let Ok((hm, _)) = m.match_hand(lab, &frame.depth, &frame.intrinsics, &cfg) else {
            return;
        };
        s.hands += 1;
        for p in &hm.c3d {
            s.pairs += 1;
            let [u, v] = p.pixel;
            let (Some(Some(q)), Some(&tl)) = (t.points.get(u, v), t.labels.get(u, v)) else {
                s.off_hand += 1;
                continue;
            };
            let l = vl[p.vertex as usize];
            s.segment_ok += u64::from(l == tl);
            s.finger_ok += u64::from(label_finger(l) == label_finger(tl));
            s.pixel_label_ok += u64::from(p.label == tl);
            s.dist.push(dist_mm(t.vertices[p.vertex as usize], *q));
        }
        c3d.push(hm.c3d);
    }
    // The filters do not depend on the mode (no `max_distance`), so both lists hold the same pixels.
    let (Some(seg), Some(unc)) = (c3d.first(), c3d.get(1)) else {
        return;
    };
    assert_eq!(seg.len(), unc.len());
    for (a, b) in seg.iter().zip(unc) {
        assert_eq!(a.pixel, b.pixel);
        let [u, v] = a.pixel;
        let (Some(Some(q)), Some(&tl)) = (t.points.get(u, v), t.labels.get(u, v)) else {
            continue;
        };
        diff.both += 1;
        if a.vertex == b.vertex {
            continue;
        }
        diff.differ += 1;
        let (la, lb) = (vl[a.vertex as usize], vl[b.vertex as usize]);
        match (la == tl, lb == tl) {
            (true, false) => diff.seg_right += 1,
            (false, true) => diff.unc_right += 1,
            (false, false) => diff.neither += 1,
            (true, true) => {}
        }
        let (va, vb) = (t.vertices[a.vertex as usize], t.vertices[b.vertex as usize]);
        let (ea, eb) = (dist_mm(va, *q) as f64, dist_mm(vb, *q) as f64);
        diff.err_seg += ea;
        diff.err_unc += eb;
        diff.apart += dist_mm(va, vb) as f64;
        diff.col_seg += a.distance as f64;
        diff.col_unc += b.distance as f64;
        diff.seg_nearer += u64::from(ea < eb);
        if label_finger(lb) != label_finger(a.label) {
            diff.cross_finger += 1;
            diff.cross_err_seg += ea;
            diff.cross_err_unc += eb;
            if label_segment(lb) > 0 && label_segment(a.label) > 0 {
                diff.finger_to_finger += 1;
                diff.f2f_err_seg += ea;
                diff.f2f_err_unc += eb;
            }
        }
    }
}

/// The benchmark's corruption of `examples/track_corrupted.ron`.
fn corrupted() -> Corruption {
    Corruption {
        f_noise: 0.02,
        mislabel: 0.1,
        dropout: 0.05,
        dropout_blobs: 3,
        edge_blur: 1.5,
        false_pixels: 0.01,
        false_margin: 12,
        seed: 7,
        ..Default::default()
    }
}

fn settings() -> Vec<(&'static str, Corruption)> {
    let smooth = |smooth: f32, smooth_scale: u32, base: Corruption| Corruption {
        smooth,
        smooth_scale,
        ..base
    };
    let clean = Corruption {
        seed: 7,
        false_margin: 12,
        dropout_blobs: 3,
        ..Default::default()
    };
    let noisy = Corruption {
        f_noise: 0.08,
        ..clean
    };
    vec![
        ("clean", clean),
        ("smooth 2", smooth(2.0, 1, clean)),
        ("smooth 4", smooth(4.0, 1, clean)),
        ("smooth 8", smooth(8.0, 1, clean)),
        ("scale 4", smooth(0.0, 4, clean)),
        ("scale 8", smooth(0.0, 8, clean)),
        ("smooth 2 scale 4", smooth(2.0, 4, clean)),
        ("corrupted", corrupted()),
        ("corrupted smooth 4", smooth(4.0, 1, corrupted())),
        ("corrupted smooth 2 scale 4", smooth(2.0, 4, corrupted())),
        ("f_noise 0.08", noisy),
        ("f_noise 0.08 smooth 4", smooth(4.0, 1, noisy)),
        (
            "f_noise 0.04",
            Corruption {
                f_noise: 0.04,
                ..clean
            },
        ),
        (
            "f_noise 0.06",
            Corruption {
                f_noise: 0.06,
                ..clean
            },
        ),
    ]
}

struct Fixture {
    model: HandModel,
    skinner: Skinner,
    space: CorrespondenceSpace,
    matchers: [Matcher; 2],
}

fn fixture() -> Fixture {
    let model = builtin_hand(Side::Right);
    let skinner = Skinner::new(&model).expect("skinner");
    let space = CorrespondenceSpace::new(&model).expect("space");
    let matchers =
        [MatchMode::Segment, MatchMode::Unconstrained].map(|m| Matcher::new(&space, m).expect("matcher"));
    Fixture {
        model,
        skinner,
        space,
        matchers,
    }
}

fn benchmark_generator() -> Generator {
    Generator::new(SynthConfig {
        frames: 300,
        ..SynthConfig::default()
    })
    .expect("generator")
}

#[test]
fn clean_f_scores_near_perfect_for_both_matchers() {
    let fx = fixture();
    let mut g = benchmark_generator();
    let mut scores = [Score::default(), Score::default(), Score::default()];
    for i in [0u64, 150] {
        let frame = g.frame(i).expect("frame");
        let t = truth(&frame, &fx.model, &fx.skinner, &fx.space).expect("truth");
        score_frame(
            &frame,
            &fx.space,
            &fx.matchers,
            &t,
            &Corruption::default(),
            &mut scores,
            &mut Diff::default(),
        );
    }
    for (name, s) in ["segment", "unconstrained"].iter().zip(&scores) {
        println!(
            "{name}: {} pairs, vertex on true segment {:.2} %, median {:.2} mm, p90 {:.2} mm",
            s.pairs,
            s.pct(s.segment_ok),
            s.quantile(0.5),
            s.quantile(0.9)
        );
        assert_eq!(s.hands, 2);
        assert_eq!(s.off_hand, 0, "{name}: the clean mask is the hand");
        assert!(s.pct(s.pixel_label_ok) > 99.9, "{name}: d(clean F) is the truth");
        // Unconstrained matches near a boundary may land on the neighbouring segment's vertex.
        assert!(
            s.pct(s.segment_ok) > 85.0,
            "{name}: segment {:.2} %",
            s.pct(s.segment_ok)
        );
        assert!(
            s.quantile(0.5) < 3.0 && s.quantile(0.9) < 6.0,
            "{name}: median {}",
            s.quantile(0.5)
        );
    }
    assert_eq!(
        scores[0].segment_ok,
        scores[0].on_hand(),
        "segment mode stays on the pixel's label"
    );
}

/// Where d()'s hue bounds sit between adjacent fingers' vertex hues (finger segments 1–3 only):
/// the constraint can only change a match where F falls in a part of its bin without vertices.
#[test]
#[ignore = "a printout for the analysis of the matching table"]
fn hue_gaps_between_fingers() {
    let fx = fixture();
    let (colors, labels) = (fx.space.colors(), fx.space.vertex_labels());
    let hues = |f: usize| -> Vec<f32> {
        colors
            .iter()
            .zip(labels)
            .filter(|(_, l)| label_finger(**l) == f && label_segment(**l) > 0)
            .map(|(c, _)| c[0])
            .collect()
    };
    println!("| fingers | max hue of lower | d() bound | min hue of upper | gap |");
    println!("|---|---|---|---|---|");
    for f in 0..4 {
        let lo = hues(f).into_iter().fold(f32::MIN, f32::max);
        let hi = hues(f + 1).into_iter().fold(f32::MAX, f32::min);
        println!(
            "| {f}/{} | {lo:.4} | {:.4} | {hi:.4} | {:.4} |",
            f + 1,
            fx.space.hue_bounds[f],
            hi - lo
        );
    }
}

#[test]
#[ignore = "long: ~60 frames × 12 settings; run with --ignored --nocapture"]
fn matching_quality_table() {
    let frames: u64 = std::env::var("SHARPY_MQ_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60)
        .clamp(1, 300);
    let only = std::env::var("SHARPY_MQ_ONLY").unwrap_or_default();
    let fx = fixture();
    let mut g = benchmark_generator();
    let settings: Vec<_> = settings()
        .into_iter()
        .filter(|(n, _)| n.contains(only.as_str()))
        .collect();
    let mut scores = vec![[Score::default(), Score::default(), Score::default()]; settings.len()];
    let mut diffs = vec![Diff::default(); settings.len()];
    for k in 0..frames {
        let i = k * 300 / frames;
        let frame = g.frame(i).expect("frame");
        let Some(t) = truth(&frame, &fx.model, &fx.skinner, &fx.space) else {
            continue;
        };
        for (((_, c), s), d) in settings.iter().zip(scores.iter_mut()).zip(diffs.iter_mut()) {
            score_frame(&frame, &fx.space, &fx.matchers, &t, c, s, d);
        }
    }
    println!(
        "\ncorrespondence quality, {frames} frames of tour (640x480, seed 0); per matched pair of C3d, on-hand pairs:"
    );
    println!(
        "| setting | matcher | pairs/hand | off-hand % | d(F) = true seg % | vertex on true seg % | on true finger % | mean mm | RMS mm | median mm | p90 mm | > 20 mm % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for ((name, _), s) in settings.iter().zip(&scores) {
        for (mode, s) in ["segment", "unconstrained", "segment, true labels"].iter().zip(s) {
            println!(
                "| {name} | {mode} | {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                s.pairs as f64 / s.hands.max(1) as f64,
                100.0 * s.off_hand as f64 / s.pairs.max(1) as f64,
                s.pct(s.pixel_label_ok),
                s.pct(s.segment_ok),
                s.pct(s.finger_ok),
                s.mean(),
                s.rms(),
                s.quantile(0.5),
                s.quantile(0.9),
                s.over(20.0)
            );
        }
    }
    println!("\npixels where the two matchers chose different vertices (on-hand):");
    println!(
        "| setting | differ % | only segment-mode on true seg % | only unconstrained % | neither % | unconstrained crosses finger % | mean err segment mm | mean err unconstrained mm | segment nearer % | vertices apart mm | colour dist segment | colour dist unconstrained | cross-finger err segment / unconstrained mm | finger-to-finger % of all | its err segment / unconstrained mm |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for ((name, _), d) in settings.iter().zip(&diffs) {
        let n = d.differ.max(1) as f64;
        let pct = |x: u64| 100.0 * x as f64 / n;
        let nc = d.cross_finger.max(1) as f64;
        let nf = d.finger_to_finger.max(1) as f64;
        println!(
            "| {name} | {:.2} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.1} | {:.2} | {:.4} | {:.4} | {:.2} / {:.2} | {:.3} | {:.2} / {:.2} |",
            100.0 * d.differ as f64 / d.both.max(1) as f64,
            pct(d.seg_right),
            pct(d.unc_right),
            pct(d.neither),
            pct(d.cross_finger),
            d.err_seg / n,
            d.err_unc / n,
            pct(d.seg_nearer),
            d.apart / n,
            d.col_seg / n,
            d.col_unc / n,
            d.cross_err_seg / nc,
            d.cross_err_unc / nc,
            100.0 * d.finger_to_finger as f64 / d.both.max(1) as f64,
            d.f2f_err_seg / nf,
            d.f2f_err_unc / nf
        );
    }
}
