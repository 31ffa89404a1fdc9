//! Metrics on hand-made keypoints give the numbers worked out by hand; the JSONL path gives the
//! same report as the in-memory one.

use sharpy_hand::Side;
use sharpy_hand::builtin::builtin_hand;
use sharpy_messages::TrackStatus;
use sharpy_tracking::metrics::{EstimateSample, Evaluator, ShapeModels, TruthSample, evaluate_jsonl};

fn truth(side: Side, z: f64) -> TruthSample {
    let mut kp = [[0.0; 3]; 21];
    for (k, p) in kp.iter_mut().enumerate() {
        *p = [0.01 * k as f64, -0.02, z];
    }
    TruthSample {
        side,
        keypoints: kp,
        betas: vec![0.0; 10],
    }
}

/// Keypoint k moved along x by 10, 20 or 40 mm (7 each).
fn estimate(t: &TruthSample, status: TrackStatus) -> EstimateSample {
    let mut kp = t.keypoints;
    for (k, p) in kp.iter_mut().enumerate() {
        p[0] += [0.010, 0.020, 0.040][k % 3];
    }
    EstimateSample {
        side: t.side,
        status,
        keypoints: kp,
        betas: vec![0.0; 10],
    }
}

fn close(a: Option<f64>, b: f64) {
    let a = a.expect("value");
    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
}

#[test]
fn known_mepe_pck_auc() {
    let mut ev = Evaluator::new(None);
    let t = truth(Side::Right, 0.5);
    ev.add_frame(
        std::slice::from_ref(&t),
        &[estimate(&t, TrackStatus::Initialized)],
    );
    let r = ev.report();
    let right = &r.sides[0];
    assert_eq!(right.side, "right");
    close(right.mepe_mm, 70.0 / 3.0);
    close(right.pck15_pct, 100.0 / 3.0);
    close(right.pck30_pct, 200.0 / 3.0);
    close(right.auc_0_50, (0.8 + 0.6 + 0.2) / 3.0);
    assert_eq!(right.per_keypoint_mepe_mm.len(), 21);
    close(Some(right.per_keypoint_mepe_mm[2]), 40.0);
    assert_eq!(right.failure_rate, None, "one frame: nothing after the first");

    // A second frame where the hand is missed: MEPE unchanged, PCK and AUC halved.
    ev.add_frame(std::slice::from_ref(&t), &[]);
    let r = ev.report();
    let right = &r.sides[0];
    assert_eq!(right.missed, 1);
    close(right.mepe_mm, 70.0 / 3.0);
    close(right.pck15_pct, 50.0 / 3.0);
    close(right.pck30_pct, 100.0 / 3.0);
    close(right.auc_0_50, 0.8 / 3.0);
    // A non-finite estimate counts as missed, and a wrong-side estimate does not match.
    let mut bad = estimate(&t, TrackStatus::Tracking);
    bad.keypoints[3][1] = f64::NAN;
    ev.add_frame(std::slice::from_ref(&t), &[bad]);
    let mut left = estimate(&t, TrackStatus::Tracking);
    left.side = Side::Left;
    ev.add_frame(std::slice::from_ref(&t), &[left]);
    let r = ev.report();
    let side = |name: &str| r.sides.iter().find(|s| s.side == name).expect("side");
    assert_eq!(side("right").missed, 3);
    // That left estimate is a false hand: the frame has no left hand. The right ones are not.
    assert_eq!((side("left").false_hands, side("right").false_hands), (1, 0));
    assert_eq!(r.false_hand_frames, 1);
    assert!(
        r.table()
            .contains("false hands (an estimated side the frame does not have) in 1 of 4 frames"),
        "{}",
        r.table()
    );
}

#[test]
fn exact_keypoints_are_perfect() {
    let mut ev = Evaluator::new(None);
    let t = truth(Side::Left, 0.6);
    let mut e = estimate(&t, TrackStatus::Tracking);
    e.keypoints = t.keypoints;
    ev.add_frame(std::slice::from_ref(&t), &[e]);
    let r = ev.report();
    close(r.sides[0].mepe_mm, 0.0);
    close(r.sides[0].pck15_pct, 100.0);
    close(r.sides[0].auc_0_50, 1.0);
}

#[test]
fn failure_rate_counts_reinitialisations_after_the_first() {
    let mut ev = Evaluator::new(None);
    let t = truth(Side::Right, 0.5);
    use TrackStatus::*;
    for s in [Initialized, Tracking, Lost, Initialized, Tracking] {
        ev.add_frame(std::slice::from_ref(&t), &[estimate(&t, s)]);
    }
    let r = ev.report();
    assert_eq!(r.sides[0].reinitialised, 2);
    close(r.sides[0].failure_rate, 0.5);
}

#[test]
fn shape_error_is_the_mean_vertex_distance() {
    let right = builtin_hand(Side::Right);
    let shape = ShapeModels::new(&[&right]).expect("model");
    let mut b = vec![0.0; 10];
    b[0] = 1.0;
    b[4] = -0.5;
    // Brute force: both shaped meshes in full.
    let shaped = |beta: &[f64]| -> Vec<[f64; 3]> {
        right
            .v_template
            .iter()
            .enumerate()
            .map(|(v, p)| {
                [0, 1, 2].map(|a| {
                    p[a] + (0..10)
                        .map(|k| right.shapedirs[(v * 3 + a) * 10 + k] * beta[k])
                        .sum::<f64>()
                })
            })
            .collect()
    };
    let (m0, m1) = (shaped(&[0.0; 10]), shaped(&b));
    let expect = 1000.0
        * m0.iter()
            .zip(&m1)
            .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
            .sum::<f64>()
        / m0.len() as f64;
    let got = shape.shape_error_mm(Side::Right, &b, &[0.0; 10]).expect("error");
    assert!((got - expect).abs() < 1e-9, "{got} vs {expect}");
    assert!(got > 1.0, "one unit of β0 is 5 % of the size: {got} mm");
    assert_eq!(shape.shape_error_mm(Side::Left, &b, &[0.0; 10]), None);
    assert_eq!(shape.shape_error_mm(Side::Right, &b[..9], &[0.0; 10]), None);

    let mut ev = Evaluator::new(Some(shape));
    let t = truth(Side::Right, 0.5);
    let mut e = estimate(&t, TrackStatus::Tracking);
    e.betas = b.clone();
    ev.add_frame(std::slice::from_ref(&t), &[e]);
    close(ev.report().sides[0].shape_error_mm, expect);
    close(ev.report().sides[0].shape_error_final_mm, expect);
}

#[test]
fn jsonl_rows_give_the_same_report() {
    let shape = || ShapeModels::new(&[&builtin_hand(Side::Left), &builtin_hand(Side::Right)]).ok();
    let mut ev = Evaluator::new(shape());
    let mut lines = Vec::new();
    for f in 0..6u64 {
        let tr = truth(Side::Right, 0.5 + 0.01 * f as f64);
        let tl = truth(Side::Left, 0.45);
        let status = if f == 0 {
            TrackStatus::Initialized
        } else {
            TrackStatus::Tracking
        };
        let mut er = estimate(&tr, status);
        er.betas[1] = 0.1 * f as f64;
        let el = estimate(&tl, status);
        let ests: Vec<EstimateSample> = if f == 3 {
            vec![er.clone()]
        } else {
            vec![el.clone(), er.clone()]
        };
        ev.add_frame(&[tl.clone(), tr.clone()], &ests);
        let hand = |e: &EstimateSample| {
            serde_json::json!({
                "side": e.side, "status": if e.status == TrackStatus::Initialized { "initialized" } else { "tracking" },
                "keypoints": e.keypoints, "betas": e.betas, "trans": [0.0, 0.0, 0.5], "energy": 1.0
            })
        };
        let truth_hand =
            |t: &TruthSample| serde_json::json!({"side": t.side, "keypoints": t.keypoints, "betas": t.betas});
        let row = serde_json::json!({
            "frame": f, "timestamp_ns": f * 33_333_333,
            "hands": ests.iter().map(hand).collect::<Vec<_>>(),
            "ground_truth": {"hands": [truth_hand(&tl), truth_hand(&tr)]},
        });
        lines.push(row.to_string());
    }
    lines.push(String::new());
    lines.push(serde_json::json!({"frame": 6, "timestamp_ns": 0, "hands": []}).to_string());
    let text = lines.join("\n");
    let from_file = evaluate_jsonl(text.as_bytes(), shape()).expect("jsonl");
    assert_eq!(from_file, ev.report());
    assert_eq!(
        from_file.frames, 6,
        "the row without ground truth is not evaluated"
    );
    let table = from_file.table();
    println!("{table}");
    assert!(table.contains("left") && table.contains("right") && table.contains("all"));

    let broken = "{\"frame\": 0, \"hands\": [{\"side\": \"right\", \"keypoints\": [[0,0,0]]}], \"ground_truth\": {\"hands\": []}}";
    let err = evaluate_jsonl(broken.as_bytes(), None).expect_err("21 keypoints");
    assert!(
        err.to_string().contains("line 1") && err.to_string().contains("keypoints"),
        "{err}"
    );
}
