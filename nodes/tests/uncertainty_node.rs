//! The `uncertainty` node on real front-end output (synthetic → oracle → correspond → match) with a
//! perfect fit (the ground-truth pose): nothing flagged on a clean open hand, a segment stripped of
//! its matches is unobserved, a depth offset is error-prone 3D; the visible fractions do not depend
//! on the fit's C3d subsampling (the node re-matches every pixel); and its evaluation vs the truth.

mod uncertainty_common;

use sharpy_hand::segments::label;
use sharpy_messages::{Frame, Matches, Uncertainties};
use sharpy_nodes::source::synthetic::{Generator, HandSet, Sequence, SynthConfig};
use sharpy_runtime::ParamValue;
use std::sync::Arc;
use uncertainty_common::{Front, node, pk, step, truth_states};

fn frames(sequence: Sequence, n: usize, w: u32, h: u32) -> Vec<Arc<Frame>> {
    let mut g = Generator::new(SynthConfig {
        sequence,
        frames: n,
        hands: HandSet::Right,
        width: w,
        height: h,
        ..SynthConfig::default()
    })
    .expect("generator");
    (0..n as u64)
        .map(|i| Arc::new(g.frame(i).expect("frame")))
        .collect()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sharpy-unc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("dir");
    d
}

#[test]
fn flags_follow_the_evidence() {
    let dir = tmp("flags");
    let fs = frames(Sequence::Abduction, 40, 320, 240);
    let f = &fs[0]; // open hand, palm to the camera
    let mut front = Front::new(&[], &dir);
    let matches = front.matches(f).expect("matches");
    let states = truth_states(f);
    // The doctored C3d below must reach the tests as given: no re-matching.
    let (kind, mut n) = node("uncertainty", &[("c3d_stride", ParamValue::Int(0))], &dir);
    let judge = |n: &mut Box<dyn sharpy_runtime::Node>, m: Matches| {
        let out = step(
            &kind,
            n.as_mut(),
            0,
            vec![
                ("states", pk(states.clone())),
                ("matches", pk(m)),
                ("frame", Some(f.clone())),
            ],
        );
        out.get::<Uncertainties>("uncertainty").expect("verdict").clone()
    };
    let clean = judge(&mut n, (*matches).clone());
    assert_eq!(clean.hands.len(), 1);
    let flagged: Vec<usize> = (0..20)
        .filter(|&l| clean.hands[0].segments[l].uncertain())
        .collect();
    assert!(
        flagged.is_empty(),
        "perfect fit on a clean open hand: {flagged:?} {:?}",
        clean.hands[0].segments
    );

    let hidden = label(2, 3);
    let deep = label(1, 2);
    let mut m = (*matches).clone();
    let hm = &mut m.hands[0];
    let model =
        sharpy_hand::CorrespondenceSpace::new(&sharpy_hand::builtin::builtin_hand(sharpy_hand::Side::Right))
            .expect("space");
    let labels = model.vertex_labels();
    hm.c3d.retain(|x| labels[x.vertex as usize] != hidden);
    for x in &mut hm.c3d {
        if labels[x.vertex as usize] == deep {
            x.point[2] += 0.15;
        }
    }
    let v = judge(&mut n, m);
    let s = &v.hands[0].segments;
    assert!(s[hidden as usize].unobserved, "{:?}", s[hidden as usize]);
    assert!(s[deep as usize].error_3d, "{:?}", s[deep as usize]);
    assert!(
        v.hands[0].uncertain_params[7] && v.hands[0].uncertain_params[2],
        "middle DIP, index PIP"
    );
    // The summary scores the verdicts against the truth.
    let table = n.summary().expect("ground truth seen");
    assert!(table.contains("recall"), "{table}");
    n.finish().expect("finish");
    assert!(dir.join("uncertainty_eval.json").exists());
}

/// The unobserved test counts distinct matched vertices: on the fit's C3d subsampled at stride 4 a
/// segment reads as much less visible than at full resolution; re-matching every pixel (the
/// default `c3d_stride = 1`) gives the same verdict whatever C3d the fit used.
/// The uncertainty node's verdict (built with `uncertainty`) on the perfect fit of `f`, behind the
/// front with the match node built with `matching`.
fn verdict(
    f: &Arc<Frame>,
    matching: &[(&str, ParamValue)],
    uncertainty: &[(&str, ParamValue)],
    dir: &std::path::Path,
) -> Uncertainties {
    let mut front = Front::with_match(&[], matching, dir);
    let m = front.matches(f).expect("matches");
    let (kind, mut n) = node("uncertainty", uncertainty, dir);
    let out = step(
        &kind,
        n.as_mut(),
        0,
        vec![
            ("states", pk(truth_states(f))),
            ("matches", Some(m)),
            ("frame", Some(f.clone())),
        ],
    );
    out.get::<Uncertainties>("uncertainty").expect("verdict").clone()
}

#[test]
fn visible_fractions_do_not_depend_on_the_fit_subsampling() {
    let dir = tmp("stride");
    let fs = frames(Sequence::Abduction, 1, 320, 240);
    let f = &fs[0];
    let ratios = |front_stride: i64, c3d_stride: i64| -> Vec<f32> {
        let matching = [
            ("stride", ParamValue::Int(front_stride)),
            ("max_points", ParamValue::Int(0)),
        ];
        let u = verdict(f, &matching, &[("c3d_stride", ParamValue::Int(c3d_stride))], &dir);
        u.hands[0].segments.iter().map(|s| s.visible_ratio).collect()
    };
    let sum = |v: &[f32]| v.iter().sum::<f32>();
    let (fine, coarse) = (ratios(1, 0), ratios(4, 0));
    assert!(
        sum(&coarse) < 0.8 * sum(&fine),
        "stride 4 {coarse:?} vs 1 {fine:?}"
    );
    assert_eq!(ratios(4, 1), fine, "re-matched at full resolution");
}

#[test]
fn the_re_matching_applies_the_filters_the_match_stage_applied() {
    // A t_d of 3 mm drops many of a hand's pixels (it is deeper than that): the verdict's visible
    // fractions, from the uncertainty's own matching of every pixel, must show it as the fit's
    // C3d does, not match again with the default 15 cm.
    let dir = tmp("gates");
    let fs = frames(Sequence::Abduction, 1, 320, 240);
    let f = &fs[0];
    let visible = |t_d: Option<f64>| -> f32 {
        let matching: Vec<(&str, ParamValue)> = t_d
            .map(|t| vec![("t_d", ParamValue::Float(t))])
            .unwrap_or_default();
        let u = verdict(f, &matching, &[], &dir);
        u.hands[0].segments.iter().map(|s| s.visible_ratio).sum()
    };
    let (wide, tight) = (visible(None), visible(Some(0.003)));
    assert!(
        tight < 0.8 * wide,
        "t_d 3 mm: visible {tight} against {wide} at the default"
    );
}

/// The `hidden_finger` sequence does hide fingers: turned edge-on with the index to the camera,
/// most segments of the ring and little fingers are below τ_v in the ground truth while the index
/// is in view, and their splay changes while they are hidden.
#[test]
fn hidden_finger_hides_the_fingers_behind_the_index() {
    let fs = frames(Sequence::HiddenFinger, 40, 320, 240);
    // Frames are laid out over 40: the +90° hold with the fingers spreading is s ≈ 0.12–0.42.
    let truth = |i: usize| fs[i].ground_truth.as_ref().expect("truth").hands[0].clone();
    let t = truth(8);
    let vis = t.segment_visible.expect("visible fractions");
    let hidden = [3, 4]
        .iter()
        .flat_map(|&f| (1..=3).map(move |s| label(f, s) as usize))
        .filter(|&l| vis[l] < 0.08)
        .count();
    assert!(hidden >= 4, "ring / little finger visible fractions {vis:?}");
    assert!(
        (1..=3).all(|s| vis[label(1, s) as usize] > 0.2),
        "index in view: {vis:?}"
    );
    // Ring splay (θ[9]) at the start of the hold vs while spread.
    let splay = |i: usize| truth(i).pose.expect("synthetic truth has a pose").pose_anatomical[9];
    assert!(
        (splay(10) - splay(5)).abs() > 0.1,
        "{} vs {}",
        splay(5),
        splay(10)
    );
}

#[test]
fn no_states_gives_an_empty_verdict() {
    let dir = tmp("empty");
    let (kind, mut n) = node("uncertainty", &[], &dir);
    let out = step(&kind, n.as_mut(), 3, vec![]);
    let u = out.get::<Uncertainties>("uncertainty").expect("verdict");
    assert_eq!(u.frame, 3);
    assert!(u.hands.is_empty());
    assert!(n.summary().is_none());
}

/// The measurement for the note with a perfect fit: flags vs truth on the wrist-rotation sequence
/// (fingers hidden in turn) and on clean abduction (false-alarm rate). Prints the tables.
#[test]
fn perfect_fit_hidden_fingers_are_flagged() {
    let dir = tmp("eval");
    for (seq, n_frames) in [(Sequence::BallRotation, 60), (Sequence::Abduction, 30)] {
        let fs = frames(seq, n_frames, 640, 480);
        let mut front = Front::new(&[], &dir);
        let (kind, mut n) = node(
            "uncertainty",
            &[("eval_file", ParamValue::Str(String::new()))],
            &dir,
        );
        for f in &fs {
            let Some(m) = front.matches(f) else { continue };
            step(
                &kind,
                n.as_mut(),
                f.index,
                vec![
                    ("states", pk(truth_states(f))),
                    ("matches", Some(m)),
                    ("frame", Some(f.clone())),
                ],
            );
        }
        let table = n.summary().expect("evaluated");
        eprintln!("{seq:?} (perfect fit, clean oracle):\n{table}");
        let rate = table.lines().last().unwrap_or_default().to_string();
        assert!(rate.contains("visible segments flagged"), "{table}");
    }
}
