//! Uncertainty flags on hand-built matches and fitted meshes: a segment without matches is
//! unobserved, wrong depths make it error-prone in 3D, a wrong correspondence image in 2D; and the
//! maps from segments to parameters and keypoints.

use sharpy_geometry::{Image, Intrinsics, RasterOptions, Rasterizer};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::segments::label;
use sharpy_hand::{CorrespondenceSpace, HandModel};
use sharpy_messages::{BBox, DetectedHand, HandMatches, LabelledHand, Match3d, Side};
use sharpy_tracking::uncertainty::{
    Eps2dUnits, SegmentModel, UncertaintyConfig, global_uncertain, judge_hand, keypoints_of,
    occluded_vertices, params_of, ratios_2d, render_correspondence, segment_keypoint,
};

/// The rest mesh turned palm-to-camera (MANO −y → camera −z) at 0.45 m.
fn fitted(model: &HandModel) -> Vec<[f32; 3]> {
    model
        .v_template
        .iter()
        .map(|v| [v[0] as f32, -v[2] as f32, (v[1] + 0.45) as f32])
        .collect()
}

/// Matches for every vertex of the given labels, data points at the fitted vertex shifted by dz.
fn matches_for(
    sm: &SegmentModel,
    verts: &[[f32; 3]],
    keep: impl Fn(u8) -> bool,
    dz: impl Fn(u8) -> f32,
) -> Vec<Match3d> {
    (0..verts.len())
        .filter(|&v| keep(sm.vertex_labels[v]))
        .map(|v| {
            let l = sm.vertex_labels[v];
            let p = verts[v];
            Match3d {
                pixel: [0, 0],
                point: [p[0], p[1], p[2] + dz(l)],
                normal: [0.0, 0.0, -1.0],
                vertex: v as u32,
                label: l,
                distance: 0.0,
            }
        })
        .collect()
}

fn hand_matches(c3d: Vec<Match3d>, bbox: BBox, f: Image<[f32; 3]>, labels: Image<u8>) -> HandMatches {
    let mut pixels_per_label = [0u32; 20];
    for &l in labels.data() {
        if (l as usize) < 20 {
            pixels_per_label[l as usize] += 1;
        }
    }
    HandMatches {
        labelled: LabelledHand {
            detection: DetectedHand {
                side: Side::Right,
                score: 1.0,
                bbox,
                mask: labels.map(|&l| if l < 20 { 255 } else { 0 }),
                correspondence: f,
                detector: None,
                landmarks: None,
            },
            labels,
            pixels_per_label,
        },
        c3d,
        c2d: Vec::new(),
        median_depth: 0.45,
        filters: sharpy_tracking::matching::MatchConfig::default().filters(),
    }
}

fn empty_crop() -> (BBox, Image<[f32; 3]>, Image<u8>) {
    (
        BBox {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
        },
        Image::new(1, 1, [0.0; 3]),
        Image::new(1, 1, LabelledHand::INVALID),
    )
}

#[test]
fn segment_without_matches_is_unobserved_and_wrong_depth_is_error_3d() {
    let model = builtin_hand(Side::Right);
    let sm = SegmentModel::new(&model).expect("tables");
    let verts = fitted(&model);
    let hidden = label(1, 3); // index distal
    let deep = label(3, 2); // ring middle: 12 cm behind the fit
    let c3d = matches_for(
        &sm,
        &verts,
        |l| l != hidden,
        |l| if l == deep { 0.12 } else { 0.004 },
    );
    let (bbox, f, labels) = empty_crop();
    let hm = hand_matches(c3d, bbox, f, labels);
    let cfg = UncertaintyConfig::default();
    let u = judge_hand(&cfg, &sm, Side::Right, &hm, &verts, None, None).expect("judge");
    for (l, s) in u.segments.iter().enumerate() {
        let l = l as u8;
        assert_eq!(s.unobserved, l == hidden, "label {l}: {s:?}");
        assert_eq!(s.error_3d, l == deep, "label {l}: {s:?}");
        assert!(!s.error_2d);
    }
    assert_eq!(u.segments[hidden as usize].visible_ratio, 0.0);
    assert!((u.segments[deep as usize].error_3d_ratio - 1.0).abs() < 1e-6);
    assert!((u.segments[0].visible_ratio - 1.0).abs() < 1e-6);
    // Parameters: index DIP (θ3) and ring PIP (θ10); nothing else.
    let flagged: Vec<usize> = (0..23).filter(|&p| u.uncertain_params[p]).collect();
    assert_eq!(flagged, vec![3, 10]);
    // Keypoints: the index tip (8); the ring DIP and tip (15, 16) through the chain.
    let kps: Vec<usize> = (0..21).filter(|&k| u.uncertain_keypoints[k]).collect();
    assert_eq!(kps, vec![8, 15, 16]);
}

#[test]
fn few_matches_below_tau_v_and_distinct_vertices_count_once() {
    let model = builtin_hand(Side::Right);
    let sm = SegmentModel::new(&model).expect("tables");
    let verts = fitted(&model);
    let l = label(2, 1);
    let seg: Vec<usize> = (0..verts.len()).filter(|&v| sm.vertex_labels[v] == l).collect();
    // 5 % of the vertices, each matched 10 times: still 5 % matched → unobserved.
    let n = (seg.len() as f64 * 0.05).ceil() as usize;
    let mut c3d = matches_for(&sm, &verts, |x| x != l, |_| 0.0);
    for &v in seg.iter().take(n) {
        for _ in 0..10 {
            c3d.push(Match3d {
                pixel: [0, 0],
                point: verts[v],
                normal: [0.0, 0.0, -1.0],
                vertex: v as u32,
                label: l,
                distance: 0.0,
            });
        }
    }
    let (bbox, f, labels) = empty_crop();
    let u = judge_hand(
        &UncertaintyConfig::default(),
        &sm,
        Side::Right,
        &hand_matches(c3d, bbox, f, labels),
        &verts,
        None,
        None,
    )
    .expect("judge");
    let s = u.segments[l as usize];
    assert!(s.unobserved, "{s:?}");
    assert!((s.visible_ratio as f64 - n as f64 / seg.len() as f64).abs() < 1e-6);
}

#[test]
fn wrong_correspondences_are_error_2d() {
    let model = builtin_hand(Side::Right);
    let space = CorrespondenceSpace::new(&model).expect("space");
    let sm = SegmentModel::new(&model).expect("tables");
    let verts = fitted(&model);
    let intr = Intrinsics::new(600.0, 600.0, 319.5, 239.5, 640, 480).expect("intrinsics");
    let bbox = BBox {
        x0: 100,
        y0: 60,
        x1: 540,
        y1: 420,
    };
    let mut raster = Rasterizer::new(RasterOptions::default());
    let fv = render_correspondence(&mut raster, &sm, &verts, &intr, &bbox).expect("render");
    assert_eq!(fv.size(), (440, 360));
    let covered = fv.data().iter().filter(|c| !c[0].is_nan()).count();
    assert!(covered > 5000, "the hand covers {covered} pixels");
    // Predicted F: the rendered one, except that the middle finger's middle segment is given the
    // ring finger's code (hue shifted by one finger) — a mislabelled finger.
    let wrong = label(2, 2);
    // As the oracle's `mislabel` does: shift the hue by the difference of the finger hues.
    let shift = (space.finger_hues[3] - space.finger_hues[2]) as f32;
    let predicted = fv.map(|c| {
        if c[0].is_nan() {
            [0.0; 3]
        } else if space.label_of(*c) == wrong {
            [c[0] + shift, c[1], c[2]]
        } else {
            *c
        }
    });
    // Labels by the rendered (true) code so that the wrong pixels stay in the segment's S2d.
    let labels = fv.map(|c| {
        if c[0].is_nan() {
            LabelledHand::INVALID
        } else {
            space.label_of(*c)
        }
    });
    let c3d = matches_for(&sm, &verts, |_| true, |_| 0.0);
    let hm = hand_matches(c3d, bbox, predicted, labels);
    let u = judge_hand(
        &UncertaintyConfig::default(),
        &sm,
        Side::Right,
        &hm,
        &verts,
        Some(&fv),
        None,
    )
    .expect("judge");
    for (l, s) in u.segments.iter().enumerate() {
        assert_eq!(s.error_2d, l as u8 == wrong, "label {l}: {s:?}");
    }
    assert!(u.segments[wrong as usize].error_2d_ratio > 0.9);
    // Same threshold in the reference's 8-bit units.
    let byte = UncertaintyConfig {
        eps_2d: 0.1 * 255.0,
        eps_2d_units: Eps2dUnits::Byte,
        ..UncertaintyConfig::default()
    };
    let u2 = judge_hand(&byte, &sm, Side::Right, &hm, &verts, Some(&fv), None).expect("judge");
    assert_eq!(u.segments, u2.segments);
}

#[test]
fn ratios_2d_counts_pixels_outside_the_render_in_the_denominator_only() {
    let labels = Image::from_vec(4, 1, vec![7, 7, 7, 7]).expect("img");
    let predicted =
        Image::from_vec(4, 1, vec![[0.5; 3], [0.9, 0.5, 0.5], [0.9, 0.5, 0.5], [0.5; 3]]).expect("img");
    let rendered = Image::from_vec(4, 1, vec![[0.5; 3], [0.5; 3], [f32::NAN; 3], [0.5; 3]]).expect("img");
    let r = ratios_2d(&labels, &predicted, &rendered, 0.15).expect("ratios");
    assert!((r[7] - 0.25).abs() < 1e-6);
    let small = Image::new(2, 1, 0u8);
    assert!(ratios_2d(&small, &predicted, &rendered, 0.15).is_err());
}

#[test]
fn vertex_count_mismatch_is_an_error() {
    let model = builtin_hand(Side::Right);
    let sm = SegmentModel::new(&model).expect("tables");
    let (bbox, f, labels) = empty_crop();
    let hm = hand_matches(Vec::new(), bbox, f, labels);
    assert!(
        judge_hand(
            &UncertaintyConfig::default(),
            &sm,
            Side::Right,
            &hm,
            &[[0.0; 3]; 3],
            None,
            None
        )
        .is_err()
    );
}

#[test]
fn maps_to_params_and_keypoints() {
    let mut u = [false; 20];
    u[label(0, 1) as usize] = true; // thumb metacarpal segment → CMC params
    let p = params_of(&u);
    assert_eq!((0..23).filter(|&i| p[i]).collect::<Vec<_>>(), vec![16, 17, 18]);
    let k = keypoints_of(&u);
    assert_eq!((0..21).filter(|&i| k[i]).collect::<Vec<_>>(), vec![2, 3, 4]);
    // Palm regions: no anatomical parameter, the finger's base keypoint and everything distal.
    let mut palm = [false; 20];
    palm[label(4, 0) as usize] = true;
    assert!(params_of(&palm).iter().all(|x| !x));
    assert_eq!(
        (0..21).filter(|&i| keypoints_of(&palm)[i]).collect::<Vec<_>>(),
        vec![17, 18, 19, 20]
    );
    assert!(!global_uncertain(&palm));
    for f in 0..3 {
        palm[label(f, 0) as usize] = true;
    }
    assert!(global_uncertain(&palm));
    assert!(keypoints_of(&palm)[0]);
    assert_eq!(segment_keypoint(label(1, 2)), 7);
    assert_eq!(segment_keypoint(label(1, 0)), 5);
    assert_eq!(segment_keypoint(label(0, 3)), 4);
}

/// Depth (mm) of the fitted mesh's own front surface at each pixel, 0 where it is absent.
fn depth_of(verts: &[[f32; 3]], intr: &Intrinsics) -> Image<u16> {
    let mut depth = Image::new(intr.width, intr.height, 0u16);
    for v in verts {
        let uv = intr.project(v.map(f64::from)).expect("in front");
        if let Some((x, y)) = intr.pixel_of(uv)
            && let Some(d) = depth.get_mut(x, y)
        {
            let mm = (v[2] * 1000.0).round() as u16;
            if *d == 0 || mm < *d {
                *d = mm;
            }
        }
    }
    depth
}

#[test]
fn matched_vertices_behind_observed_depth_are_hidden_not_seen() {
    let model = builtin_hand(Side::Right);
    let sm = SegmentModel::new(&model).expect("tables");
    let verts = fitted(&model);
    let intr = Intrinsics::new(600.0, 600.0, 320.0, 240.0, 640, 480).expect("camera");
    let mut depth = depth_of(&verts, &intr);
    // Nothing in front of the mesh: only the hand's own back surface (the mesh is ~2–3 cm thick
    // at most, so a 5 cm margin sees through it) — no vertex is hidden, and a pixel without a
    // reading hides nothing.
    assert!(occluded_vertices(&verts, &depth, &intr, 0.05).iter().all(|&o| !o));
    // An occluder 3 cm in front of the index finger (label 1, all four of its regions).
    let index: Vec<usize> = (0..verts.len())
        .filter(|&v| sm.vertex_labels[v] / 4 == 1)
        .collect();
    for &v in &index {
        let (x, y) = intr
            .pixel_of(intr.project(verts[v].map(f64::from)).expect("front"))
            .expect("in image");
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            if let Some(d) = depth.get_mut(x + dx, y + dy) {
                *d = ((verts[v][2] - 0.03) * 1000.0) as u16;
            }
        }
    }
    let hidden = occluded_vertices(&verts, &depth, &intr, 0.01);
    for &v in &index {
        assert!(hidden[v], "index vertex {v} is behind the occluder");
    }
    // Every vertex is matched, yet the index reads unobserved once the occlusion test sees the
    // depth; without the depth, or with margin 0 (the paper's plain count), it reads visible.
    let c3d = matches_for(&sm, &verts, |_| true, |_| 0.0);
    let (bbox, f, labels) = empty_crop();
    let hm = hand_matches(c3d, bbox, f, labels);
    let cfg = UncertaintyConfig::default();
    let observed = Some((&depth, &intr));
    let plain = judge_hand(&cfg, &sm, Side::Right, &hm, &verts, None, None).expect("judge");
    let paper = UncertaintyConfig {
        occlusion_margin: 0.0,
        ..cfg
    };
    let margin0 = judge_hand(&paper, &sm, Side::Right, &hm, &verts, None, observed).expect("judge");
    assert_eq!(plain.segments, margin0.segments);
    let seen = judge_hand(&cfg, &sm, Side::Right, &hm, &verts, None, observed).expect("judge");
    for l in 0..20u8 {
        let (p, s) = (plain.segments[l as usize], seen.segments[l as usize]);
        assert!(!p.unobserved, "label {l} plain");
        assert_eq!(s.unobserved, l / 4 == 1, "label {l}: {s:?}");
        // The 3D test still judges every matched vertex.
        assert_eq!(p.error_3d_ratio, s.error_3d_ratio);
    }
    // A vertex outside the image is never hidden.
    let far = [[10.0f32, 0.0, 0.45]];
    assert_eq!(occluded_vertices(&far, &depth, &intr, 0.01), vec![false]);
}

#[test]
fn observations_mostly_of_another_segment_or_no_hand_are_wrong() {
    use sharpy_tracking::uncertainty::eval::wrong_observations;
    let model = builtin_hand(Side::Right);
    let space = CorrespondenceSpace::new(&model).expect("space");
    let colour_of = |l: u8| {
        *space
            .colors()
            .iter()
            .find(|&&c| space.label_of(c) == l)
            .expect("a colour of the label")
    };
    let (a, b) = (colour_of(0), colour_of(5));
    // Crop at x = 2..8 of an 8×1 frame; hand 1 everywhere except x = 7.
    let bbox = BBox {
        x0: 2,
        y0: 0,
        x1: 8,
        y1: 1,
    };
    let index = Image::from_fn(8, 1, |x, _| if x == 7 { 0 } else { 1 });
    // True labels: 0, 0, 5, 5, 5 at x = 2..7.
    let truth = Image::from_fn(8, 1, |x, _| if x < 4 { a } else { b });
    // Predicted: 0, 0, 0 (one of three wrong), 1, 1 (both truly 5), 2 (off the hand).
    let labels = Image::from_vec(6, 1, vec![0, 0, 0, 1, 1, 2]).expect("labels");
    let wrong = wrong_observations(&labels, &bbox, &index, 1, &truth, &space);
    assert_eq!(wrong.len(), 20);
    assert!(!wrong[0], "one wrong pixel of three is not most");
    assert!(wrong[1], "both pixels show another segment");
    assert!(wrong[2], "its pixel shows no hand");
    assert!(!wrong[3], "a segment without pixels has no wrong observations");
    // Another hand's pixels are no more this hand's than the background.
    assert!(wrong_observations(&labels, &bbox, &index, 2, &truth, &space)[0]);
}
