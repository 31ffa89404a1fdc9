//! The anatomical pose on the built-in hand: positive bend flexes every finger toward the palm
//! (−y on MANO's axes, the side opposite the dorsal knuckles) on both hands, and the reference
//! limits give a closed fist without fingers passing through the palm plane wildly.

use sharpy_hand::anatomical::{ANATOMICAL_AXIS, ANATOMICAL_LIMITS, ANATOMICAL_NAMES, AxisKind};
use sharpy_hand::builtin::builtin_hand;
use sharpy_hand::model::Side;
use sharpy_hand::pose::HandParams;
use sharpy_hand::skinning::{Skinner, TIP_TO_KEYPOINT};

#[test]
fn positive_bend_curls_fingertips_toward_the_palm() {
    for side in [Side::Right, Side::Left] {
        let s = Skinner::new(&builtin_hand(side)).expect("valid model");
        let mut out = s.output();
        s.forward_hand(&HandParams::default(), &mut out).expect("axes");
        let rest = out.keypoints;
        for (i, name) in ANATOMICAL_NAMES.iter().enumerate() {
            if ANATOMICAL_AXIS[i] != AxisKind::Bend || name.starts_with("thumb_cmc") {
                continue;
            }
            let mut p = HandParams::default();
            p.theta[i] = 0.6;
            s.forward_hand(&p, &mut out).expect("axes");
            let finger = match &name[..3] {
                "thu" => 0,
                "ind" => 1,
                "mid" => 2,
                "rin" => 3,
                _ => 4,
            };
            let kp = TIP_TO_KEYPOINT[finger];
            let dy = out.keypoints[kp][1] - rest[kp][1];
            assert!(dy < -0.003, "{side:?} {name}: fingertip moved {dy} m in y");
        }
    }
}

#[test]
fn left_and_right_built_in_hands_mirror_under_the_same_theta() {
    let (r, l) = (builtin_hand(Side::Right), builtin_hand(Side::Left));
    let (sr, sl) = (Skinner::new(&r).expect("right"), Skinner::new(&l).expect("left"));
    let (mut or, mut ol) = (sr.output(), sl.output());
    let mut p = HandParams::default();
    for (i, t) in p.theta.iter_mut().enumerate() {
        let (lo, hi) = ANATOMICAL_LIMITS[i];
        *t = lo + (hi - lo) * (0.3 + 0.02 * i as f64);
    }
    sr.forward_hand(&p, &mut or).expect("axes");
    sl.forward_hand(&p, &mut ol).expect("axes");
    for (a, b) in or.keypoints.iter().zip(&ol.keypoints) {
        assert!(
            (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6 && (a[2] + b[2]).abs() < 1e-6,
            "{a:?} vs {b:?}"
        );
    }
}
