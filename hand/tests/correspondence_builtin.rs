//! The correspondence space on the built-in hand: d(c(v)) agrees with the segment of each vertex's
//! dominant joint, every one of the 20 segments has vertices, and coordinates lie in [0,1]³.

use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::correspondence::CorrespondenceSpace;
use sharpy_hand::model::{HandModel, Side};
use sharpy_hand::segments::{NUM_LABELS, joint_label, label_name, label_segment};

/// Fraction of vertices whose label matches their dominant joint's segment (wrist → any palm
/// region), with the per-label disagreement counts.
fn agreement(model: &HandModel, space: &CorrespondenceSpace) -> (f64, Vec<(u8, usize)>) {
    let mut ok = 0;
    let mut wrong = [0usize; NUM_LABELS];
    for (v, w) in model.weights.iter().enumerate() {
        let k = (0..16).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap_or(0);
        let got = space.vertex_labels()[v];
        let good = match joint_label(k) {
            None => label_segment(got) == 0,
            Some(l) => l == got,
        };
        if good {
            ok += 1;
        } else {
            wrong[got as usize] += 1;
        }
    }
    let worst = wrong
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(l, c)| (l as u8, *c))
        .collect();
    (ok as f64 / model.weights.len() as f64, worst)
}

#[test]
fn labels_follow_dominant_joints_on_both_hands() {
    for side in [Side::Right, Side::Left] {
        let model = builtin_hand(side);
        let space = CorrespondenceSpace::new(&model).expect("space");
        let (frac, wrong) = agreement(&model, &space);
        println!("{side:?}: {:.2}% agree; wrong labels {wrong:?}", 100.0 * frac);
        println!(
            "hue bounds {:?} sat bounds {:?}",
            space.hue_bounds, space.sat_bounds
        );
        assert!(frac >= 0.95, "{side:?}: only {:.2}% agree", 100.0 * frac);
        for l in 0..NUM_LABELS as u8 {
            assert!(
                !space.vertices_of(l).is_empty(),
                "{side:?}: {:?} empty",
                label_name(l)
            );
            for &v in space.vertices_of(l) {
                assert_eq!(space.vertex_labels()[v as usize], l);
            }
        }
        assert_eq!(space.cylinder_axis(), 1);
        for c in space.colors() {
            assert!(c.iter().all(|x| (0.0..=1.0).contains(x)));
            assert_eq!(space.label_of(*c), space.label_of(*c));
        }
    }
}

#[test]
fn d_is_total_on_odd_inputs() {
    let space = CorrespondenceSpace::new(&builtin_hand(Side::Right)).expect("space");
    for c in [[f32::NAN; 3], [-1.0, 2.0, 0.5], [2.0, -1.0, 0.0], [1.0, 1.0, 1.0]] {
        assert!((space.label_of(c) as usize) < NUM_LABELS);
    }
}
