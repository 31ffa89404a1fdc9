//! Segment-constrained matching on a rendered frame with ground-truth F: the matched vertex lies
//! on the true surface; the k-d trees agree with brute force; the filters drop what they should.

mod front_common;

use front_common::{scene, truth_detection};
use sharpy_geometry::{Image, Intrinsics};
use sharpy_hand::Side;
use sharpy_messages::{BBox, DetectedHand, LabelledHand};
use sharpy_tracking::labels::label_detection;
use sharpy_tracking::matching::{MatchConfig, MatchMode, Matcher};

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn percentile(v: &mut [f32], p: f64) -> f32 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * p) as usize]
}

#[test]
fn truth_f_matches_the_true_surface() {
    for side in [Side::Right, Side::Left] {
        let s = scene(side);
        let (lab, _) = label_detection(&s.space, &truth_detection(&s)).expect("labels");
        for mode in [MatchMode::Segment, MatchMode::Unconstrained] {
            let m = Matcher::new(&s.space, mode).expect("matcher");
            let cfg = MatchConfig {
                mode,
                stride: 1,
                max_points: 0,
                ..MatchConfig::default()
            };
            let (hm, stats) = m
                .match_hand(&lab, &s.frame.depth, &s.frame.intrinsics, &cfg)
                .expect("match");
            let mut d: Vec<f32> = hm
                .c3d
                .iter()
                .map(|c| 1000.0 * dist(c.point, s.vertices[c.vertex as usize]))
                .collect();
            let n = d.len();
            let within5 = d.iter().filter(|&&x| x < 5.0).count() as f64 / n as f64;
            let med = percentile(&mut d, 0.5);
            let p90 = percentile(&mut d, 0.9);
            println!(
                "{side:?} {mode:?}: {} of {} pixels matched (t_d {}, t_n {}); vertex–surface distance median {med:.2} mm, \
                 90 % {p90:.2} mm, {:.1} % within 5 mm; median depth {:.3} m",
                stats.matched,
                stats.candidates,
                stats.depth_gate,
                stats.normal_gate,
                100.0 * within5,
                hm.median_depth
            );
            assert!(stats.matched as f64 > 0.8 * stats.candidates as f64);
            assert_eq!(
                stats.depth_gate, 0,
                "one hand, no background: nothing is far from the median"
            );
            assert!(med < 3.0 && p90 < 6.0, "median {med} p90 {p90}");
            assert!(within5 > 0.85);
            assert!((hm.median_depth - 0.5).abs() < 0.05);
            // Segment mode never crosses a segment.
            if mode == MatchMode::Segment {
                let vl = s.space.vertex_labels();
                assert!(hm.c3d.iter().all(|c| vl[c.vertex as usize] == c.label));
            }
            // C2d on the default 2-px grid: about a quarter of the labelled pixels.
            let ratio = hm.c2d.len() as f64 / stats.labelled as f64;
            assert!((ratio - 0.25).abs() < 0.02, "c2d ratio {ratio}");
            assert!(hm.c3d.iter().all(|c| {
                (c.normal[0].powi(2) + c.normal[1].powi(2) + c.normal[2].powi(2) - 1.0).abs() < 1e-4
            }));
        }
    }
}

#[test]
fn trees_agree_with_brute_force() {
    let s = scene(Side::Right);
    let colors = s.space.colors();
    let labels = s.space.vertex_labels();
    let seg = Matcher::new(&s.space, MatchMode::Segment).expect("matcher");
    let all = Matcher::new(&s.space, MatchMode::Unconstrained).expect("matcher");
    let mut x = 12345u64;
    let mut rnd = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 40) as f32 / (1u64 << 24) as f32
    };
    for _ in 0..2000 {
        let c = [rnd(), rnd(), rnd()];
        let label = s.space.label_of(c);
        let brute = |pred: &dyn Fn(usize) -> bool| {
            (0..colors.len())
                .filter(|&v| pred(v))
                .map(|v| dist(c, colors[v]))
                .fold(f32::INFINITY, f32::min)
        };
        let (_, d_seg) = seg.nearest(label, c).expect("label has vertices");
        let (_, d_all) = all.nearest(label, c).expect("any vertex");
        assert!((d_seg - brute(&|v| labels[v] == label)).abs() < 1e-5);
        assert!((d_all - brute(&|_| true)).abs() < 1e-5);
        assert!(d_all <= d_seg + 1e-6);
    }
}

/// A flat square of one label facing the camera at 0.5 m; F is one vertex's c(v).
fn plane_case(depth_of: impl Fn(u32, u32) -> u16) -> (LabelledHand, Image<u16>, Intrinsics, Matcher, u32) {
    let s = scene(Side::Right);
    let m = Matcher::new(&s.space, MatchMode::Segment).expect("matcher");
    let label = 9u8;
    let v = s.space.vertices_of(label)[0];
    let f = s.space.colors()[v as usize];
    let intr = Intrinsics::default_vga();
    let bbox = BBox {
        x0: 300,
        y0: 200,
        x1: 320,
        y1: 220,
    };
    let det = DetectedHand {
        side: Side::Right,
        score: 1.0,
        bbox,
        mask: Image::new(20, 20, 255),
        correspondence: Image::new(20, 20, f),
        detector: None,
        landmarks: None,
    };
    let lab = LabelledHand {
        labels: Image::new(20, 20, label),
        pixels_per_label: [0; 20],
        detection: det,
    };
    let depth = Image::from_fn(intr.width, intr.height, depth_of);
    (lab, depth, intr, m, v)
}

fn one(cfg_stride: u32) -> MatchConfig {
    MatchConfig {
        stride: cfg_stride,
        max_points: 0,
        ..MatchConfig::default()
    }
}

#[test]
fn flat_plane_keeps_every_pixel_and_finds_the_vertex() {
    let (lab, depth, intr, m, v) = plane_case(|_, _| 500);
    let (hm, st) = m.match_hand(&lab, &depth, &intr, &one(1)).expect("match");
    assert_eq!(st.candidates, 400);
    assert_eq!(st.matched, 400);
    assert!(hm.c3d.iter().all(|c| c.distance < 1e-6));
    let c = hm.c3d[0];
    assert!(c.vertex == v || c.distance == 0.0);
    assert!(
        (c.normal[2] + 1.0).abs() < 1e-5,
        "faces the camera: {:?}",
        c.normal
    );
    assert!((c.point[2] - 0.5).abs() < 1e-6);
    assert!((c.point[0] - (300.0 - 319.5) * 0.5 / 600.0).abs() < 1e-6);
    assert_eq!(hm.median_depth, 0.5);
    assert_eq!(hm.c2d.len(), 100, "c2d on the default 2-px grid");
    // Stride 2 keeps a quarter, anchored at the frame origin.
    let (hm2, st2) = m.match_hand(&lab, &depth, &intr, &one(2)).expect("match");
    assert_eq!(st2.matched, 100);
    assert!(hm2.c3d.iter().all(|c| c.pixel[0] % 2 == 0 && c.pixel[1] % 2 == 0));
    // The cap grows the stride.
    let capped = MatchConfig {
        max_points: 50,
        ..one(1)
    };
    let (_, st3) = m.match_hand(&lab, &depth, &intr, &capped).expect("match");
    assert!(st3.stride >= 3 && st3.matched <= 50, "{st3:?}");
}

#[test]
fn far_behind_pixel_is_dropped_by_t_d() {
    let (lab, depth, intr, m, _) = plane_case(|u, v| if (u, v) == (310, 210) { 900 } else { 500 });
    let (hm, st) = m.match_hand(&lab, &depth, &intr, &one(1)).expect("match");
    assert_eq!(st.depth_gate, 1);
    assert!(hm.c3d.iter().all(|c| c.pixel != [310, 210]));
    // Its four neighbours' normals point sideways: the normal gate takes them.
    assert_eq!(st.normal_gate, 4);
    assert_eq!(st.matched, 400 - 5);
    // Within t_d it stays (the gate is on |z − median| > 0.15 m).
    let (lab, depth, intr, m, _) = plane_case(|u, v| if (u, v) == (310, 210) { 640 } else { 500 });
    let (_, st) = m.match_hand(&lab, &depth, &intr, &one(1)).expect("match");
    assert_eq!(st.depth_gate, 0);
}

#[test]
fn grazing_surface_is_dropped_by_t_n() {
    // 20 mm deeper per column at about 1 mm per pixel: |n_z| ≈ 0.05 < 0.1. The box spans 400 mm,
    // so t_d is widened to isolate t_n.
    let (lab, depth, intr, m, _) = plane_case(|u, _| (500 + 20 * u.saturating_sub(290)) as u16);
    let cfg = MatchConfig {
        t_depth: 1.0,
        ..one(1)
    };
    let (_, st) = m.match_hand(&lab, &depth, &intr, &cfg).expect("match");
    assert_eq!(st.normal_gate, 400, "{st:?}");
    // 2 mm per column: |n_z| ≈ 0.4, kept.
    let (lab, depth, intr, m, _) = plane_case(|u, _| (500 + 2 * u.saturating_sub(290)) as u16);
    let (_, st) = m.match_hand(&lab, &depth, &intr, &cfg).expect("match");
    assert_eq!(st.normal_gate, 0, "{st:?}");
}

#[test]
fn missing_depth_and_max_distance() {
    let (mut lab, depth, intr, m, _) = plane_case(|u, v| if u < 305 && v < 205 { 0 } else { 500 });
    let (hm, st) = m.match_hand(&lab, &depth, &intr, &one(1)).expect("match");
    assert_eq!(st.no_depth, 25);
    assert!(hm.c3d.len() < 375);
    // A far-off F with a tight max_distance: nothing survives.
    lab.detection.correspondence.fill([1.0, 0.0, 0.0]);
    let cfg = MatchConfig {
        max_distance: 0.05,
        ..one(1)
    };
    let (hm, st) = m.match_hand(&lab, &depth, &intr, &cfg).expect("match");
    assert!(hm.c3d.is_empty() && st.too_far > 0, "{st:?}");
}

#[test]
fn bad_inputs_are_errors() {
    let (mut lab, depth, intr, m, _) = plane_case(|_, _| 500);
    let small = Image::new(320, 240, 500u16);
    assert!(m.match_hand(&lab, &small, &intr, &one(1)).is_err());
    lab.detection.bbox = BBox {
        x0: 630,
        y0: 200,
        x1: 650,
        y1: 220,
    };
    assert!(m.match_hand(&lab, &depth, &intr, &one(1)).is_err());
}

#[test]
fn normals_are_the_geometry_crates_4_neighbour_normals() {
    let s = scene(Side::Right);
    let (lab, _) = label_detection(&s.space, &truth_detection(&s)).expect("labels");
    let m = Matcher::new(&s.space, MatchMode::Segment).expect("matcher");
    let (hm, _) = m
        .match_hand(&lab, &s.frame.depth, &s.frame.intrinsics, &one(1))
        .expect("match");
    let pts = sharpy_geometry::backproject(&s.frame.depth, &s.frame.intrinsics).expect("points");
    let normals = sharpy_geometry::normals_from_points(&pts);
    for c in &hm.c3d {
        let n = normals.get(c.pixel[0], c.pixel[1]).expect("pixel");
        let p = pts.get(c.pixel[0], c.pixel[1]).expect("pixel");
        assert!((0..3).all(|a| (n[a] - c.normal[a]).abs() < 1e-5 && (p[a] - c.point[a]).abs() < 1e-6));
    }
}
