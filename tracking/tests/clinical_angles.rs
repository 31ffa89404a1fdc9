//! The clinical angle math on hand-built keypoints with known abduction and flexion, on both
//! sides, the 3-frame validity filter and the running statistics.

use sharpy_messages::Side;
use sharpy_tracking::clinical::{
    AngleStats, FilterRule, Measure, Moments, ValidityFilter, abduction, dependent_segments, flexion,
    measures,
};

type Kp = [[f64; 3]; 21];

/// A right hand in MANO's frame (fingers along −x, thumb side +z, back of the hand +y), wrist at
/// the origin. Per finger: abduction (deg, positive away from the middle finger, in the palm plane)
/// and flexion at the three joints (deg, positive towards the palm, −y).
fn hand(abd: [f64; 5], flex: [[f64; 3]; 5]) -> Kp {
    let mut kp = [[0.0; 3]; 21];
    // MCP positions (thumb: CMC) and the sign that turns "away from middle" into +z or −z.
    let base = [
        [-0.03, 0.0, 0.04],
        [-0.09, 0.0, 0.025],
        [-0.095, 0.0, 0.005],
        [-0.09, 0.0, -0.015],
        [-0.08, 0.0, -0.035],
    ];
    let away = [1.0, 1.0, 1.0, -1.0, -1.0];
    let lens = [0.04, 0.025, 0.02];
    for f in 0..5 {
        let k0 = 1 + 4 * f;
        kp[k0] = base[f];
        // The finger's direction in the palm plane: −x rotated by the abduction towards ±z.
        let a = (abd[f] * away[f]).to_radians();
        let dir = [-a.cos(), 0.0, a.sin()];
        let mut p = base[f];
        let mut pitch = 0.0f64;
        for j in 0..3 {
            // The thumb chain starts at the CMC: its first "flexion" is a tilt of the metacarpal
            // that the measure does not see (it is measured from CMC→MCP on).
            pitch += if f == 0 && j == 0 {
                0.0
            } else {
                flex[f][if f == 0 { j - 1 } else { j }].to_radians()
            };
            let (c, s) = (pitch.cos(), pitch.sin());
            let d = [dir[0] * c, -s, dir[2] * c];
            p = [
                p[0] + lens[j] * d[0],
                p[1] + lens[j] * d[1],
                p[2] + lens[j] * d[2],
            ];
            kp[k0 + j + 1] = p;
        }
    }
    kp
}

fn mirror(kp: &Kp) -> Kp {
    kp.map(|p| [p[0], p[1], -p[2]])
}

fn rotate(kp: &Kp) -> Kp {
    // An arbitrary rigid motion: the angles must not depend on where the hand is.
    let (a, b) = (0.7f64, -0.4f64);
    kp.map(|p| {
        let x = [
            p[0],
            p[1] * a.cos() - p[2] * a.sin(),
            p[1] * a.sin() + p[2] * a.cos(),
        ];
        let y = [
            x[0] * b.cos() + x[2] * b.sin(),
            x[1],
            -x[0] * b.sin() + x[2] * b.cos(),
        ];
        [y[0] + 0.1, y[1] - 0.05, y[2] + 0.5]
    })
}

#[test]
fn abduction_and_flexion_of_a_built_hand() {
    let abd = [25.0, 12.0, 0.0, 8.0, 15.0];
    // Index with MCP hyperextension; ring strongly flexed.
    let flex = [
        [20.0, 10.0, 0.0],
        [-20.0, 30.0, 10.0],
        [10.0, 45.0, 20.0],
        [60.0, 70.0, 30.0],
        [5.0, 10.0, 5.0],
    ];
    let kp = hand(abd, flex);
    for (name, kp, side) in [
        ("right", kp, Side::Right),
        ("right moved", rotate(&kp), Side::Right),
        ("left", mirror(&kp), Side::Left),
        ("left moved", rotate(&mirror(&kp)), Side::Left),
    ] {
        let a = abduction(&kp, side);
        for f in [0usize, 1, 3, 4] {
            // The middle finger is the reference: its MCP→PIP direction is −x (abduction 0).
            let got = a[f].expect("defined");
            assert!(
                (got - abd[f]).abs() < 1e-6,
                "{name}: finger {f} abduction {got} vs {}",
                abd[f]
            );
        }
        for (f, want) in flex.iter().enumerate().skip(1) {
            let fl = flexion(&kp, side, f);
            for (j, (got, want)) in fl.iter().zip(want).enumerate() {
                let got = got.expect("defined");
                assert!(
                    (got - want).abs() < 1e-6,
                    "{name}: finger {f} joint {j}: {got} vs {want}"
                );
            }
        }
        let th = flexion(&kp, side, 0);
        assert!(th[2].is_none(), "the thumb has no DIP");
        assert!(
            (th[0].unwrap_or(f64::NAN) - 20.0).abs() < 1e-6,
            "{name}: thumb MCP {:?}",
            th[0]
        );
        assert!(
            (th[1].unwrap_or(f64::NAN) - 10.0).abs() < 1e-6,
            "{name}: thumb IP {:?}",
            th[1]
        );
    }
}

#[test]
fn adduction_is_negative_and_middle_deviation_is_measured() {
    // Index crossing towards the middle finger: negative abduction.
    let kp = hand([10.0, -5.0, 0.0, -3.0, 0.0], [[0.0; 3]; 5]);
    let a = abduction(&kp, Side::Right);
    assert!((a[1].unwrap_or(0.0) + 5.0).abs() < 1e-6);
    assert!((a[3].unwrap_or(0.0) + 3.0).abs() < 1e-6);
    // The middle finger against the palm axis (wrist → middle MCP): the MCP sits a little
    // towards the thumb (z = 0.005 over 0.095), so the finger along −x deviates by atan(0.005/0.095).
    let expect = -(0.005f64 / 0.095).atan().to_degrees();
    assert!(
        (a[2].unwrap_or(0.0) - expect).abs() < 1e-6,
        "{:?} vs {expect}",
        a[2]
    );
}

#[test]
fn measures_list_every_finger_and_skip_the_thumb_dip() {
    let kp = hand([0.0; 5], [[10.0; 3]; 5]);
    let m = measures(&kp, Side::Right);
    assert_eq!(m.len(), 5 * 4 - 1);
    assert!(!m.iter().any(|(f, me, _)| *f == 0 && *me == Measure::DipFlexion));
    assert!(m.iter().all(|(_, _, d)| d.is_some()));
}

#[test]
fn degenerate_keypoints_give_none() {
    let kp = [[0.0; 3]; 21];
    assert!(abduction(&kp, Side::Right).iter().all(|a| a.is_none()));
    assert!(flexion(&kp, Side::Right, 2).iter().all(|a| a.is_none()));
    let nan = [[f64::NAN; 3]; 21];
    assert!(measures(&nan, Side::Left).iter().all(|(_, _, d)| d.is_none()));
}

#[test]
fn filter_discards_for_three_frames() {
    let mut f = ValidityFilter::new(3);
    let segs = dependent_segments(1, Measure::McpFlexion); // index 5, 6, 7
    assert_eq!(segs, vec![5, 6, 7]);
    let mut flags = [false; 20];
    f.push(Some(&flags));
    assert!(f.valid(&segs));
    flags[6] = true;
    f.push(Some(&flags)); // uncertain now
    assert!(!f.valid(&segs));
    f.push(Some(&[false; 20])); // 1 frame ago
    assert!(!f.valid(&segs));
    f.push(None); // 2 frames ago: still within the last 3 frames
    assert!(!f.valid(&segs));
    f.push(Some(&[false; 20])); // 3 frames ago: outside
    assert!(f.valid(&segs));
    // Other fingers were never affected, except abduction through the middle finger reference.
    let mut g = ValidityFilter::new(3);
    let mut m = [false; 20];
    m[9] = true; // middle proximal
    g.push(Some(&m));
    assert!(g.valid(&dependent_segments(1, Measure::McpFlexion)));
    assert!(!g.valid(&dependent_segments(1, Measure::Abduction)));
}

#[test]
fn all_in_window_discards_only_a_run_of_three() {
    assert_eq!(ValidityFilter::new(3).rule(), FilterRule::AnyInWindow);
    for r in FilterRule::ALL {
        assert_eq!(FilterRule::from_name(r.name()), Some(r));
    }
    assert_eq!(FilterRule::from_name("sometimes"), None);
    let mut f = ValidityFilter::with_rule(3, FilterRule::AllInWindow);
    let segs = dependent_segments(1, Measure::McpFlexion); // index 5, 6, 7
    let mut bad = [false; 20];
    bad[6] = true;
    // Flags at 1, 2 (two in a row), a gap, then 4, 5, 6, 7 (a run of four).
    let pattern = [false, true, true, false, true, true, true, true, false];
    let expect = [true, true, true, true, true, true, false, false, true];
    for (k, (&u, &e)) in pattern.iter().zip(&expect).enumerate() {
        f.push(Some(if u { &bad } else { &[false; 20] }));
        assert_eq!(f.valid(&segs), e, "frame {k}");
    }
    // No verdict counts as certain and breaks a run.
    let mut g = ValidityFilter::with_rule(3, FilterRule::AllInWindow);
    g.push(Some(&bad));
    g.push(Some(&bad));
    g.push(None);
    g.push(Some(&bad));
    assert!(g.valid(&segs));
    // A window of 1: both rules discard exactly the flagged frames.
    for r in FilterRule::ALL {
        let mut h = ValidityFilter::with_rule(1, r);
        h.push(Some(&bad));
        assert!(!h.valid(&segs));
        h.push(Some(&[false; 20]));
        assert!(h.valid(&segs));
    }
}

#[test]
fn moments_and_stats() {
    let mut m = Moments::default();
    for x in [1.0, 2.0, 3.0, 4.0] {
        m.add(x);
    }
    assert!((m.mean - 2.5).abs() < 1e-12);
    assert!((m.variance().unwrap_or(0.0) - 5.0 / 3.0).abs() < 1e-12);
    let mut s = AngleStats::default();
    s.add(10.0, true, Some(9.0));
    s.add(50.0, false, Some(9.0));
    assert_eq!(s.all.n, 2);
    assert_eq!(s.valid.n, 1);
    assert!((s.kept() - 0.5).abs() < 1e-12);
    assert!((s.abs_error_valid.mean - 1.0).abs() < 1e-12);
    assert!((s.abs_error_all.mean - 21.0).abs() < 1e-12);
}
