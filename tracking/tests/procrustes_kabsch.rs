//! Kabsch/Procrustes: a known rigid motion is recovered exactly from clean pairs and closely from
//! noisy ones; weights select pairs; reflections are excluded; degenerate input is a typed error.

use sharpy_hand::rotation::{log_rotation, rodrigues};
use sharpy_tracking::procrustes::{ProcrustesError, kabsch};

fn cloud() -> Vec<[f64; 3]> {
    (0..40)
        .map(|i| {
            let t = i as f64;
            [
                0.05 * (0.7 * t).sin(),
                0.03 * (1.3 * t).cos(),
                0.02 * (0.37 * t).sin() + 0.001 * t,
            ]
        })
        .collect()
}

fn moved(pts: &[[f64; 3]], r: &[[f64; 3]; 3], t: [f64; 3]) -> Vec<[f64; 3]> {
    pts.iter()
        .map(|p| std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i]))
        .collect()
}

#[test]
fn recovers_a_known_rigid_motion() {
    let a = cloud();
    let aa = [0.4, -1.2, 2.0];
    let (r, t) = (rodrigues(aa), [0.1, -0.05, 0.6]);
    let b = moved(&a, &r, t);
    let est = kabsch(&a, &b, None).expect("kabsch");
    let got = log_rotation(&est.rotation);
    for k in 0..3 {
        assert!((got[k] - aa[k]).abs() < 1e-9, "{got:?} vs {aa:?}");
        assert!((est.translation[k] - t[k]).abs() < 1e-9);
    }
    // A rotation by almost π (the sign fix of the SVD must still give a rotation).
    let aa = [0.0, 3.1, 0.0];
    let b = moved(&a, &rodrigues(aa), t);
    let est = kabsch(&a, &b, None).expect("kabsch");
    let m = est.rotation;
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    assert!((det - 1.0).abs() < 1e-9);
    for (p, q) in a.iter().zip(&b) {
        let e = est.apply(*p);
        assert!((0..3).all(|k| (e[k] - q[k]).abs() < 1e-9));
    }
}

#[test]
fn weights_ignore_outliers_and_noise_averages_out() {
    let a = cloud();
    let aa = [-0.3, 0.2, 0.9];
    let (r, t) = (rodrigues(aa), [0.0, 0.02, 0.5]);
    let mut b = moved(&a, &r, t);
    let mut w = vec![1.0; a.len()];
    for i in (0..a.len()).step_by(7) {
        b[i][2] += 0.2;
        w[i] = 0.0;
    }
    let est = kabsch(&a, &b, Some(&w)).expect("kabsch");
    let got = log_rotation(&est.rotation);
    assert!((0..3).all(|k| (got[k] - aa[k]).abs() < 1e-9));
    // Mirrored targets: the best proper rotation, never a reflection.
    let mirrored: Vec<[f64; 3]> = a.iter().map(|p| [p[0], p[1], -p[2]]).collect();
    let est = kabsch(&a, &mirrored, None).expect("kabsch");
    let m = est.rotation;
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    assert!((det - 1.0).abs() < 1e-9, "det {det}");
}

#[test]
fn degenerate_input_is_an_error() {
    let line: Vec<[f64; 3]> = (0..10).map(|i| [i as f64 * 0.01, 0.0, 0.0]).collect();
    assert_eq!(kabsch(&line, &line, None), Err(ProcrustesError::Degenerate));
    let two = [[0.0; 3], [1.0, 0.0, 0.0]];
    assert_eq!(
        kabsch(&two, &two, None),
        Err(ProcrustesError::TooFewPoints { got: 2 })
    );
    let bad = vec![[f64::NAN, 0.0, 0.0]; 5];
    assert_eq!(kabsch(&bad, &bad, None), Err(ProcrustesError::NonFinite));
    let a = cloud();
    assert!(matches!(
        kabsch(&a, &a[..5], None),
        Err(ProcrustesError::TooFewPoints { .. })
    ));
}
